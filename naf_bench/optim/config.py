"""Settings of the hand optimisers: grasp transfer (paper Eq. 6-7) and demo synthesis."""

from __future__ import annotations

from dataclasses import dataclass

from naf_bench.errors import NafBenchError

INIT_MODES = ("above", "around_scene", "cone")
"""Values of ``OptimConfig.init``."""
INIT_JOINTS = ("flat", "mid_range")
"""Values of ``OptimConfig.init_joints``."""
SEARCHES = ("standard", "thorough")
"""Values of ``OptimConfig.search``."""
TILT_CENTRES = ("demo", "palm_down")
"""Values of ``OptimConfig.tilt_centre``."""


@dataclass(frozen=True)
class OptimConfig:
    """Grasp-transfer optimisation (paper Eq. 6-7; SparseDFF's public code for the schedule)."""

    restarts: int = 10
    """Random initialisations optimised in parallel (SparseDFF's released optimiser: 10 hands)."""
    steps: int = 300
    """Adam steps (SparseDFF's released optimiser: 300 iterations)."""
    search: str = "standard"
    """"standard": ``restarts`` hands for ``steps`` steps; "thorough": ``thorough_restarts`` for ``thorough_steps``, a
    diagnostic of how much of a failure is the search's (not a method: it costs several trials' time)."""
    thorough_restarts: int = 40
    """Hands of the "thorough" search."""
    thorough_steps: int = 600
    """Adam steps of the "thorough" search (300 steps do not finish turning a palm 40-90 deg, docs/transfer.md)."""
    lr: float = 0.01
    """Adam learning rate at the start of the cosine schedule."""
    early_stop_tolerance: float = 3e-4
    """Stop once no restart's total energy has changed by more than this over the last ``early_stop_window`` steps
    (the energy's own unit, dimensionless; 0: run every step). The cosine schedule still spans ``steps``, so a stop
    only cuts its tail, where the rate is near zero: on monkey_back (DFF, NAF, seeds 0-3) 3e-4 stopped at steps
    241-294 with the same winner, 0.05 cm at most from the full run's (1e-3 changed one winner; docs/speed.md)."""
    early_stop_window: int = 10
    """Steps over which the early stop compares each restart's energy."""
    w_pen: float = 0.1
    """Weight of E_pen (summed depth in m of scene points inside the hand)."""
    w_spen: float = 0.01
    """Weight of E_spen (self-penetration of hand keypoints, m)."""
    w_pose: float = 0.01
    """Weight of E_pose (raw joint parameters beyond the soft limits)."""
    normalise_feature_term: bool = True
    """Divide E_feat by the field's own scale: its mean per-channel L1 difference between pairs of its support points,
    what two unrelated scene points differ by. E_feat is then about 1 for an unrelated match whatever the backbone
    (unit-length 48-d features give about 0.15 raw, so the fixed physics weights would outweigh the features); off:
    the raw mean L1 of SparseDFF's code."""
    init: str = "around_scene"
    """Where the restarts start: "around_scene" (palms ``init_distance_min_m`` to ``init_distance_max_m`` from the
    cloud's centre, anywhere over the arm's half of the table, palm towards the cloud within ``init_aim_cone_deg``),
    "above" (SparseDFF's released optimiser: palm facing straight down, ``init_height_min_m`` to
    ``init_height_max_m`` above the cloud's highest point, over a square of ``init_square_m`` centred on the cloud,
    heading within ``init_yaw_deg``) or "cone" (within ``init_cone_deg`` of one approach, ``init_distance_m`` away:
    the narrow start demo synthesis uses). Not "above" by default: from there NAF's hands mostly stay far above
    the scene (1 of 5 lifted on monkey_back against 5 of 5 from "around_scene", docs/transfer.md)."""
    init_height_min_m: float = 0.20
    """Least height of an initial palm above the cloud's highest point, "above" (m; SparseDFF: 20 cm)."""
    init_height_max_m: float = 0.30
    """Greatest height of an initial palm above the cloud's highest point, "above" (m; SparseDFF: 30 cm)."""
    init_square_m: float = 0.20
    """Side of the square, centred on the cloud's centre, over which initial palms are spread in x and y, "above"
    (m; SparseDFF: a 20 cm square, at fixed coordinates of their table)."""
    init_yaw_deg: float = 180.0
    """Initial heading about the vertical within +- this of "forearm towards the arm", "above" (degrees; 180: free,
    since the scenes turn the target about the vertical; SparseDFF fixes it, its objects are placed by hand)."""
    w_tilt: float = 0.1
    """Weight of the tilt prior, per radian of palm roll beyond ``tilt_free_roll_deg`` and of pitch beyond
    ``tilt_free_pitch_deg`` from palm-down (SparseDFF's released optimiser: 0.1; 0: no prior, as the paper's
    Eq. 7). Roll turns the palm about the finger direction, pitch tips the fingers up or down."""
    tilt_centre: str = "demo"
    """What the tilt prior measures roll and pitch from: "demo" (the demo palm's own roll and pitch from palm-down,
    which turning the scene about the vertical does not change; a departure from the released optimiser, for demos
    that do not come from the top) or "palm_down" (SparseDFF as released, its demos all top grasps). The two agree
    for a palm-down demo."""
    tilt_free_roll_deg: float = 24.0
    """Palm roll from palm-down that costs nothing (degrees; SparseDFF: 24)."""
    tilt_free_pitch_deg: float = 30.0
    """Palm pitch from palm-down that costs nothing (degrees; SparseDFF: 30)."""
    w_free_space: float = 1.0
    """Weight of the free-space term, per metre by which the hand's query points lie farther from the test cloud
    than the demo hand's same points lay from the demo cloud (beyond ``free_space_slack_m``, averaged over the points;
    :func:`~naf_bench.optim.transfer.free_space_term`). Not in the paper (0: as written): its fields are meant for
    the near-object space, but nothing in its energy keeps a hand there, and far from every point a field tends to
    the scene's mean feature, which the L1 energy prefers to any wrong part (docs/transfer.md). Applied to every
    method alike."""
    free_space_slack_m: float = 0.02
    """How much farther than the demo's a query point may lie from the cloud before the free-space term counts it
    (m): room for the clouds' differences between scenes."""
    query_jitter_m: float = 0.001
    """Standard deviation of the noise added to the query points in the feature term at the first step (m), halved
    at every step after it (SparseDFF's released optimiser: 1 mm, halved each step; 0: none). Drawn from the
    trial's generator."""
    init_distance_min_m: float = 0.20
    """Least distance of an initial palm from the cloud's centre, "around_scene" (m)."""
    init_distance_max_m: float = 0.30
    """Greatest distance of an initial palm from the cloud's centre, "around_scene" (m)."""
    init_min_elevation_deg: float = 20.0
    """Initial palm directions from the centre lie at least this far above the horizontal, "around_scene" (degrees)."""
    init_half_azimuth_deg: float = 90.0
    """Initial palm directions lie within this azimuth of -x (the arm's side), "around_scene": 90 is the arm's
    half of the table (degrees)."""
    init_aim_cone_deg: float = 30.0
    """The initial palm normal points at the cloud's centre within this angle, "around_scene" (degrees)."""
    init_distance_m: float = 0.15
    """Distance of the initial palm from the cloud's centre, "cone" (m)."""
    init_cone_deg: float = 50.0
    """Initial approach directions lie within this angle of the preferred one, "cone" (degrees)."""
    init_elevation_deg: float = 45.0
    """Elevation above the horizontal of the preferred approach direction, which comes from -x, "cone" (degrees)."""
    init_roll_deg: float = 45.0
    """Initial roll about the approach axis, uniform within +- this of "forearm towards the arm" (degrees)."""
    init_forearm_elevation_deg: float = 45.0
    """The initial forearm points towards -x (the arm) this far above the horizontal, before the roll (degrees)."""
    init_joints: str = "flat"
    """The fingers' start posture: "flat" (every joint at its flat angle, kept ``init_joint_margin`` of its range
    inside the limits) or "mid_range" (every joint half-way between its limits: SparseDFF's released optimiser, whose
    raw joint parameters start near 0 under the same sigmoid)."""
    init_joint_noise: float = 0.3
    """Standard deviation of the initial raw joint parameters around the start posture."""
    init_joint_margin: float = 0.2
    """The start posture is the flat hand with every joint kept at least this fraction of its range from its limits,
    where the sigmoid still passes gradients (at a limit it is flat and the finger could not move)."""
    joint_lr_scale: float = 4.0
    """Learning rate of the joint parameters relative to ``lr`` (1 = the paper's single rate). 4 by default, a
    departure: with one rate the 300 steps leave the fingers 0.2 rad (mean per joint) from the true grasp's even with
    flawless features, where 4 times it ends them 0.04-0.13 rad away (sanity experiment, DFF, docs/transfer.md)."""
    table_in_pen: bool = True
    """Add a grid of table-top points (z = 0) around the object to E_pen's scene points: the table is cut from the
    cloud for the features, but it is still part of the scene the hand (forearm included) must not enter."""
    table_margin_m: float = 0.25
    """The table grid covers the cloud's footprint grown by this much on each side (m)."""
    table_spacing_m: float = 0.01
    """Spacing of the table grid (m)."""
    pen_points: int = 3000
    """Scene points used for E_pen (a deterministic subsample of the cloud)."""
    trajectory_every: int = 10
    """Keep the hand parameters every this many steps for pictures."""
    reachable_restart: bool = True
    """Execute the lowest-energy restart whose grasp, pre-grasp and lift poses the arm reaches without touching the
    table, floor or pedestal (the lift test's own IK; no object geometry is used), instead of simply the lowest-energy
    one. Not in the paper, whose energy knows nothing of the arm; applied to every method alike."""
    field_minimum: bool = False
    """Also run each trial's optimisation once from the ground-truth grasp and lift-test its end (the record's
    ``field_minimum``, :mod:`naf_bench.eval.field_minimum`): a diagnostic of whether the field or the search failed.
    It reads ground truth, but nothing of it reaches the method's own grasp."""

    @property
    def search_restarts(self) -> int:
        """Hands the chosen ``search`` optimises."""
        return self.thorough_restarts if self.search == "thorough" else self.restarts

    @property
    def search_steps(self) -> int:
        """Adam steps of the chosen ``search``."""
        return self.thorough_steps if self.search == "thorough" else self.steps

    def __post_init__(self):
        if self.init not in INIT_MODES:
            raise NafBenchError(f"optim.init must be one of {', '.join(INIT_MODES)}, got {self.init!r}")
        if self.init_joints not in INIT_JOINTS:
            raise NafBenchError(f"optim.init_joints must be one of {', '.join(INIT_JOINTS)}, got {self.init_joints!r}")
        if self.tilt_centre not in TILT_CENTRES:
            raise NafBenchError(f"optim.tilt_centre must be one of {', '.join(TILT_CENTRES)}, got {self.tilt_centre!r}")
        if self.search not in SEARCHES:
            raise NafBenchError(f"optim.search must be one of {', '.join(SEARCHES)}, got {self.search!r}")
        if not 0 < self.init_height_min_m <= self.init_height_max_m:
            raise NafBenchError("optim.init_height_min_m and init_height_max_m must satisfy 0 < min <= max, got "
                                f"{self.init_height_min_m} and {self.init_height_max_m}")
        if not 0 < self.init_distance_min_m <= self.init_distance_max_m:
            raise NafBenchError("optim.init_distance_min_m and init_distance_max_m must satisfy 0 < min <= max, got "
                                f"{self.init_distance_min_m} and {self.init_distance_max_m}")
        if not -90.0 <= self.init_min_elevation_deg < 90.0 or not 0.0 < self.init_half_azimuth_deg <= 180.0:
            raise NafBenchError("optim.init_min_elevation_deg must lie in [-90, 90) and init_half_azimuth_deg in (0, 180], "
                                f"got {self.init_min_elevation_deg} and {self.init_half_azimuth_deg}")


@dataclass(frozen=True)
class SynthesisConfig:
    """Demo-grasp synthesis against the object's geometry."""

    restarts: int = 16
    """Hands optimised in parallel per round."""
    steps: int = 250
    """Adam steps per round."""
    lr: float = 0.01
    """Adam learning rate at the start of the cosine schedule."""
    joint_lr_scale: float = 5.0
    """Joint learning rate relative to ``lr``: fingers must curl a long way from the start posture."""
    rounds: int = 10
    """Rounds of optimisation (each from new random starts) before ``make-demos`` gives up."""
    oracle_rounds: int = 4
    """Rounds the oracle optimises in each test scene (all its candidates are ready before the select stage)."""
    candidates_per_round: int = 16
    """Lowest-energy hands of a round executed by the lift test (unreachable ones cost only an IK query)."""
    robust_candidates: int = 4
    """Lifting candidates (enough contacts on the part) compared by perturbation success; the most robust is kept."""
    robust_perturbations: int = 20
    """Perturbations of each kind (palm offset, palm rotation) a compared candidate is run under."""
    robust_offset_m: float = 0.01
    """Palm offset of the position perturbations, in a random direction (m)."""
    robust_angle_deg: float = 5.0
    """Palm rotation of the rotation perturbations, about a random axis through the palm origin (degrees)."""
    min_on_part_share: float = 0.7
    """Least fraction of a candidate's hand-target contacts (squeeze and hold) on the demo's parts (0-1)."""
    perturbation_seed: int = 0
    """Seed of the numpy Generator that draws the perturbation directions (the same demo meets the same ones)."""
    w_contact: float = 1.0
    """Weight of the fingertip/palm-to-part distance (m)."""
    w_pen: float = 1.0
    """Weight of the object penetration energy (summed depth, m)."""
    w_table: float = 1.0
    """Weight of the table penetration energy (summed depth, m)."""
    w_spen: float = 0.05
    """Weight of the self-penetration energy."""
    w_pose: float = 0.01
    """Weight of the pose energy."""
    w_closure: float = 0.03
    """Weight of the closure energy: the norm of the summed surface normals at the fingertips and palm
    (dimensionless, 0 when unit pushes there cancel, as a grasp that holds needs)."""
    closure_softness_m: float = 0.005
    """Length scale of the soft nearest-point weights that make each contact's surface normal smooth in its position (m)."""
    table_clearance_m: float = 0.015
    """Hand query points should stay this far above the table top (m)."""
    init_distance_m: float = 0.12
    """Initial palm distance from the target part's centre (m)."""
    init_cone_deg: float = 40.0
    """Initial approach directions within this angle of the preferred one (degrees)."""
    init_elevation_deg: float = 65.0
    """Elevation of the preferred approach, which comes from -x (degrees; 90: from straight above)."""
    max_palm_tilt_deg: float = 180.0
    """Largest angle of the palm normal from straight down (degrees), held by the ``tilt`` energy term and by skipping
    candidates beyond it; 180 lets any tilt through. The paper's grasps come from the top (its appendix turns the
    toys about the vertical only "so that the dexterous hand can grasp it from the top"): each demo states its own
    limit in experiments/paper.toml (30 where a top grasp passes the lift test and the robustness bar, else the
    smallest measured to pass; docs/transfer.md), and the oracle's grasps in the test scenes keep this default."""
    w_tilt: float = 1.0
    """Weight of the tilt term: radians of palm tilt beyond ``max_palm_tilt_deg``."""
    object_points: int = 3000
    """Object surface points used for the penetration energy."""
