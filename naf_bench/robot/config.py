"""Settings of the robot (UR10e + Shadow Hand): placement, gains, wrist lock, arm IK.

Kept apart from :mod:`naf_bench.robot.model` so that :mod:`naf_bench.config`
can gather it without importing MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RobotConfig:
    """The UR10e + Shadow Hand: placement, gains, wrist lock, arm IK."""

    base_x_m: float = -0.75
    """World x of the arm's base (m); the table spans x in [-0.5, 0.5]."""
    base_y_m: float = 0.0
    """World y of the arm's base (m)."""
    base_z_m: float = 0.0
    """World z of the base's mounting plane, the top of its pedestal (m); the table top is 0."""
    base_yaw_rad: float = math.pi
    """Rotation of the base about world z (rad); pi points the zero pose (arm stretched along base -x) at the table."""
    pedestal_radius_m: float = 0.1
    """Half width of the square pedestal column under the base (m)."""
    floor_z_m: float = -0.75
    """Height of the floor the pedestal stands on (m); the world builder's floor plane."""
    hand_mount_yaw_rad: float = 0.0
    """Rotation of the hand about the flange axis (rad)."""
    wrist_lock_wrj1_rad: float = 0.0
    """Locked angle of WRJ1, the wrist's radial/ulnar deviation about the wrist's y axis (rad), range [-0.489, 0.14]."""
    wrist_lock_wrj0_rad: float = 0.0
    """Locked angle of WRJ0, the wrist's flexion about the palm's x axis (rad; positive bends the palm side), range [-0.698, 0.489]."""
    gravity_compensation: bool = True
    """Cancel gravity on every robot body (the controller of a real arm does); objects still feel gravity."""
    arm_kp_shoulder_nm_per_rad: float = 8000.0
    """Position gain of the shoulder pan, shoulder lift and elbow actuators (N m / rad)."""
    arm_kp_wrist_nm_per_rad: float = 1500.0
    """Position gain of the three wrist actuators (N m / rad)."""
    arm_dampratio: float = 1.0
    """Damping of the arm actuators relative to critical (dimensionless)."""
    hand_kp_scale: float = 5.0
    """Factor on the gymnasium-robotics finger gains (kp 1); DESIGN section 4 measured x5-10 holding 150-300 g."""
    hand_forcerange_scale: float = 5.0
    """Factor on the finger actuators' force limits, kept equal to ``hand_kp_scale`` so each saturates at the original error (dimensionless)."""
    ik_position_tol_m: float = 0.001
    """IK succeeds only when the hand root lands within this distance of its target (m)."""
    ik_rotation_tol_rad: float = 0.017453292519943295
    """IK succeeds only when the hand root's orientation is within this angle of its target (rad; 1 degree)."""
    ik_max_steps: int = 150
    """Damped least-squares iterations per IK start."""
    ik_restarts: int = 8
    """Seeded random starts tried after the fixed ones (home and a palm-down reach)."""
    ik_seed: int = 0
    """Seed of the IK's random starts (same target -> same answer)."""
    ik_clearance_m: float = 0.005
    """Minimum distance between the robot and the table, floor or pedestal (and between distant robot links) at an IK solution (m)."""
