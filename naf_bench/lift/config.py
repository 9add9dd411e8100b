"""Settings of the lift test (kept apart from naf_bench.lift.protocol so the config imports stay light)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LiftConfig:
    """The lift-test protocol and its success thresholds."""

    pregrasp_offset_m: float = 0.10
    """Distance of the pre-grasp back along the approach axis (m)."""
    open_fraction: float = 0.5
    """Pre-grasp fingers: this fraction of the way from the grasp joints to the flat hand (0 = grasp)."""
    approach_time_s: float = 1.0
    """Time of the straight approach from pre-grasp to grasp (s)."""
    close_time_s: float = 0.6
    """Time to close the fingers from the pre-grasp to the grasp joints (s)."""
    squeeze_time_s: float = 0.4
    """Time to push the finger targets on to the squeeze joints (s)."""
    lift_height_m: float = 0.20
    """How far the palm is raised (m)."""
    lift_time_s: float = 1.5
    """Time of the lift (s)."""
    hold_time_s: float = 2.0
    """Time the object is held at the top (s)."""
    penetration_limit_m: float = 0.01
    """Deepest allowed hand penetration of an object or the table at the grasp pose (m)."""
    success_height_m: float = 0.15
    """Minimum rise of the target above its rest height at the end (m)."""
    max_drift_m: float = 0.03
    """Maximum motion of the target relative to the palm during the hold (m)."""
    sample_period_s: float = 0.02
    """Interval between samples of contacts, drift and the recording (s); physics steps run in between."""
