"""Settings of the lift test (kept apart from naf_bench.lift.protocol so the config imports stay light).

Every physics-facing setting of the grasp controller lives here; docs/lift_test.md gives the measured reason for
each default. Joint angles are in rad, closing travel is measured along each joint's closing direction
(:data:`naf_bench.lift.controller.CLOSE_DIRECTION`).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LiftConfig:
    """The lift-test protocol, its grasp controller and its success thresholds."""

    pregrasp_offset_m: float = 0.10
    """Distance of the pre-grasp back along the approach axis (palm +y) (m)."""
    open_fraction: float = 0.5
    """Pre-shape: every finger joint this fraction of the way from its grasp angle to the flat hand, 0 rad (0 = the grasp; dimensionless)."""
    approach_time_s: float = 2.0
    """Time of the straight approach from pre-grasp to grasp, fingers in the pre-shape (s); at 1 s the arm's lag
    made the moved monkey_back grasp drop at 7 of 10 in-context headings (docs/lift_test.md)."""
    close_time_s: float = 0.6
    """Close: every finger joint's target moves from the pre-shape to the grasp angle in this time, all together (s)."""
    squeeze_time_s: float = 0.4
    """Squeeze: the closing joints' targets go on from the grasp angle towards grasp + ``close_overshoot_rad`` in this time (s)."""
    close_overshoot_rad: float = 0.6
    """Closing joints aim this far beyond their grasp angle, clipped to the joint range (rad)."""
    contact_margin_rad: float = 0.3
    """Once a finger's closing links touch the target, its closing joints stop at their angle then plus this (rad)."""
    grip_max_error_rad: float = 0.3
    """Bound on |target - angle| of every finger servo from the close on (rad): the grip torque per actuator stays <= kp x this."""
    lift_height_m: float = 0.20
    """How far the palm is raised (m)."""
    lift_time_s: float = 1.5
    """Time of the lift (s)."""
    hold_time_s: float = 2.0
    """Time the object is held at the top (s)."""
    penetration_limit_m: float = 0.015
    """Deepest allowed penetration of a palm, forearm or arm link into an object or the table at the grasp pose, fingers in the pre-shape (m)."""
    knocked_tilt_deg: float = 20.0
    """A target tilted more than this between the start and the end of the approach was knocked over (deg)."""
    knocked_shift_m: float = 0.03
    """A target whose centre of mass moved more than this between the start and the end of the approach was pushed away (m)."""
    success_height_m: float = 0.15
    """Minimum rise of the target above its rest height at the end (m)."""
    max_drift_m: float = 0.03
    """Maximum motion of the target relative to the palm during the hold (m)."""
    launch_margin_m: float = 0.10
    """A target not lifted that peaked more than this above the lift height, or ended more than this below its rest
    height (off the table), was flung by the grasp: outcome "launched", not "dropped" (m)."""
    sample_period_s: float = 0.02
    """Interval between samples of contacts, drift and the recording (s); physics steps run in between."""
