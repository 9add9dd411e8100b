"""Gradient-based hand optimisation (paper Eq. 6-7, SparseDFF's schedule).

A batch of hands (one per random initialisation) is optimised in parallel
with Adam and a cosine learning-rate schedule; the lowest final energy wins.
:func:`optimise_hands` is generic over the energy; :func:`transfer_grasp` is
the paper's feature-matching energy

    E(beta) + w_pen E_pen + w_spen E_spen + w_pose E_pose,

with ``E(beta)`` the L1 difference between the field's features at the
hand's query points and the demo hand's, *averaged* over query points and
channels (SparseDFF's code takes the same mean; the paper writes the plain L1
norm) and, by default (``normalise_feature_term``), divided by the field's own
scale (:func:`feature_scale`: what two unrelated points of it differ by), so
that the weights 0.1 / 0.01 / 0.01 on E_pen, E_spen and E_pose weigh the
features alike for every backbone and field; E_pen over the scene cloud,
E_spen and E_pose from :mod:`naf_bench.hand.energies`. From SparseDFF's
released optimiser come two more pieces (docs/transfer.md): a tilt prior
``w_tilt * E_tilt`` (:func:`tilt_prior`, radians of palm roll and pitch beyond
free angles, measured from the demo palm's own tilt by default) and noise on
the query points of the feature term (``query_jitter_m``, halved every step,
drawn from the trial's generator).

Initialisation (``init``, the same for every method; "above" is the released
optimiser's palm-down start over the cloud): by default "around_scene", the
paper's random start: palms 20-30 cm from the cloud's
centre, anywhere above the arm's half of the table (the UR10e stands beyond
its -x edge), the palm normal (palm -y) towards the centre within a cone,
the forearm pointing back up towards the arm within a random roll of
``init_roll_deg``, and the fingers near flat with a little noise. "cone" is
the narrow start demo synthesis uses: ``init_distance_m`` away along a
direction within ``init_cone_deg`` of one approach. E_pen's points are the
cloud plus, by default, a grid on the table top (``table_in_pen``): the
features see no table, but the hand and its forearm must not enter it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import torch

from naf_bench.hand.energies import PointBlocks, penetration_energy, pose_energy, self_penetration_energy
from naf_bench.hand.model import HandModel, HandState
from naf_bench.optim.config import OptimConfig


@dataclass
class OptimResult:
    """The winning hand and what the optimisation did."""

    params: torch.Tensor
    """(31,) parameters of the lowest-energy hand."""
    position: np.ndarray
    """Palm position, world frame (m)."""
    rotation: np.ndarray
    """Palm rotation matrix, world frame."""
    joints: np.ndarray
    """22 joint angles (rad), order HAND_JOINTS."""
    energy: float
    """Final total energy of the winner."""
    terms: dict[str, float]
    """Final energy terms of the winner."""
    restart_energies: list[float]
    """Final total energy of every restart."""
    best_restart: int
    restart_params: torch.Tensor | None = None
    """(restarts, 31) final parameters of every restart."""
    restart_terms: dict[str, list[float]] = field(default_factory=dict)
    """Final energy terms of every restart."""
    trajectory: list[np.ndarray] = field(default_factory=list)
    """(restarts, 31) parameters every ``trajectory_every`` steps."""
    energy_history: list[list[float]] = field(default_factory=list)
    """Total energy of every restart every ``trajectory_every`` steps."""
    feature_scale: float = 1.0
    """What E_feat was divided by (:func:`feature_scale`; 1 when ``normalise_feature_term`` is off)."""
    steps_run: int = 0
    """Adam steps taken (fewer than ``cfg.steps`` when the early stop ended the run)."""


def _rotation_facing(direction: torch.Tensor, roll: torch.Tensor, forearm_towards: np.ndarray) -> torch.Tensor:
    """Rotations (B, 3, 3) whose palm normal (-y) points along -direction, rolled by ``roll`` (rad) about it.

    At zero roll the forearm (palm -z) points as nearly as it can along ``forearm_towards`` (world), so
    the fingers (palm +z) point away from it.
    """
    y = direction / direction.norm(dim=-1, keepdim=True)
    want = torch.as_tensor(forearm_towards, dtype=y.dtype).expand_as(y)
    forearm = want - (want * y).sum(-1, keepdim=True) * y  # the preferred forearm direction, perpendicular to y
    degenerate = forearm.norm(dim=-1) < 1e-6
    fallback = torch.tensor([0.0, 0.0, 1.0], dtype=y.dtype).expand_as(y)
    forearm = torch.where(degenerate[:, None], fallback - (fallback * y).sum(-1, keepdim=True) * y, forearm)
    z0 = -forearm / forearm.norm(dim=-1, keepdim=True)
    x0 = torch.linalg.cross(y, z0, dim=-1)
    c, s = torch.cos(roll)[:, None], torch.sin(roll)[:, None]
    z = c * z0 + s * x0
    x = torch.linalg.cross(y, z, dim=-1)
    return torch.stack([x, y, z], dim=-1)


def sample_directions(n: int, axis: np.ndarray, cone_deg: float, generator: torch.Generator) -> torch.Tensor:
    """``n`` unit vectors uniform on the spherical cap of half-angle ``cone_deg`` around ``axis``."""
    axis = torch.as_tensor(axis, dtype=torch.float64)
    axis = axis / axis.norm()
    cos_max = math.cos(math.radians(cone_deg))
    u = torch.rand(n, generator=generator, dtype=torch.float64)
    phi = 2 * math.pi * torch.rand(n, generator=generator, dtype=torch.float64)
    cos_t = 1 - u * (1 - cos_max)
    sin_t = torch.sqrt(1 - cos_t**2)
    helper = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64) if abs(float(axis[2])) > 0.9 else torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    e1 = torch.linalg.cross(axis, helper)
    e1 = e1 / e1.norm()
    e2 = torch.linalg.cross(axis, e1)
    return cos_t[:, None] * axis + sin_t[:, None] * (torch.cos(phi)[:, None] * e1 + torch.sin(phi)[:, None] * e2)


def preferred_approach(elevation_deg: float) -> np.ndarray:
    """Unit vector from the object towards the palm: from -x (the arm's side), ``elevation_deg`` above horizontal."""
    e = math.radians(elevation_deg)
    return np.array([-math.cos(e), 0.0, math.sin(e)])


def sample_half_dome(n: int, min_elevation_deg: float, half_azimuth_deg: float, generator: torch.Generator) -> torch.Tensor:
    """``n`` unit vectors uniform (in area) over the part of the upper sphere at least ``min_elevation_deg`` above the
    horizontal and within ``half_azimuth_deg`` of azimuth of -x (the arm's side of the table)."""
    sin_lo = math.sin(math.radians(min_elevation_deg))
    sin_e = sin_lo + (1.0 - sin_lo) * torch.rand(n, generator=generator, dtype=torch.float64)
    azimuth = math.pi + (2 * torch.rand(n, generator=generator, dtype=torch.float64) - 1) * math.radians(half_azimuth_deg)
    cos_e = torch.sqrt((1 - sin_e**2).clamp_min(0.0))
    return torch.stack([cos_e * torch.cos(azimuth), cos_e * torch.sin(azimuth), sin_e], dim=1)


def initial_params(hand: HandModel, centre: np.ndarray, cfg: OptimConfig, generator: torch.Generator, n: int | None = None,
                   top_z: float | None = None) -> torch.Tensor:
    """(n, 31) initial parameters around ``centre`` (world, m), by ``cfg.init``; see the module docstring. ``top_z``:
    the cloud's highest point (m), which "above" starts over (default: the centre's height)."""
    n = cfg.search_restarts if n is None else n
    if cfg.init == "above":
        # palm straight down over the cloud; the "roll" about the palm normal drawn below is then the heading
        facing = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64).expand(n, -1)
        top = float(centre[2]) if top_z is None else float(top_z)
        xy = (torch.rand(n, 2, generator=generator, dtype=torch.float64) - 0.5) * cfg.init_square_m
        height = cfg.init_height_min_m + (cfg.init_height_max_m - cfg.init_height_min_m) * torch.rand(
            n, 1, generator=generator, dtype=torch.float64)
        offsets = torch.cat([xy, top - float(centre[2]) + height], dim=1)
    elif cfg.init == "around_scene":
        where = sample_half_dome(n, cfg.init_min_elevation_deg, cfg.init_half_azimuth_deg, generator)
        distance = cfg.init_distance_min_m + (cfg.init_distance_max_m - cfg.init_distance_min_m) * torch.rand(
            n, 1, generator=generator, dtype=torch.float64)
        offsets = distance * where
        # the palm looks at the centre within a cone: each facing direction drawn around its own position's
        facing = torch.stack([sample_directions(1, d.numpy(), cfg.init_aim_cone_deg, generator)[0] for d in where])
    else:
        facing = sample_directions(n, preferred_approach(cfg.init_elevation_deg), cfg.init_cone_deg, generator)
        offsets = cfg.init_distance_m * facing
    # the forearm starts pointing back up towards the arm (the table is not in the cloud, so nothing in the
    # energy keeps an arm-mounted hand's forearm out of it); the roll varies within +-init_roll_deg
    spread = cfg.init_yaw_deg if cfg.init == "above" else cfg.init_roll_deg
    roll = (2 * torch.rand(n, generator=generator, dtype=torch.float64) - 1) * math.radians(spread)
    rot = _rotation_facing(facing, roll, preferred_approach(cfg.init_forearm_elevation_deg))
    pos = torch.as_tensor(np.asarray(centre, dtype=np.float64))[None] + offsets
    lo, hi = hand.lower.double(), hand.upper.double()
    if cfg.init_joints == "mid_range":  # the released optimiser's raw joints near 0: every joint half-way
        fraction = torch.full_like(lo, 0.5)
    else:
        fraction = ((0.0 - lo) / (hi - lo)).clamp(cfg.init_joint_margin, 1 - cfg.init_joint_margin)
    start = (lo + (hi - lo) * fraction).expand(n, -1)
    params = hand.pack(pos, rot, start).double()
    params[:, 9:] += cfg.init_joint_noise * torch.randn(n, params.shape[1] - 9, generator=generator, dtype=torch.float64)
    return params.to(hand.dtype)


def physics_terms(hand: HandModel, state: HandState, scene_points: torch.Tensor | PointBlocks,
                  cfg: OptimConfig) -> dict[str, torch.Tensor]:
    """The physical energies (B,) of the paper's Eq. 7, unweighted (``scene_points``: E_pen's cloud, or it prepared
    once as :class:`~naf_bench.hand.energies.PointBlocks`)."""
    return {
        "pen": penetration_energy(hand, state, scene_points),
        "spen": self_penetration_energy(hand, state),
        "pose": pose_energy(hand, state),
    }


def palm_roll_pitch(rotation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Roll and pitch (rad, (B,) each) of palms ``rotation`` (B, 3, 3) from palm-down: roll turns the palm normal
    (palm -y) about the finger direction (palm +z), pitch tips the fingers above (+) or below (-) the horizontal.
    Both are 0 for a palm facing straight down, whatever its heading."""
    normal, fingers, side = -rotation[..., 1], rotation[..., 2], rotation[..., 0]
    pitch = torch.asin(fingers[..., 2].clamp(-1.0, 1.0))
    roll = torch.atan2(side[..., 2], -normal[..., 2])
    return roll, pitch


def tilt_prior(rotation: torch.Tensor, cfg: OptimConfig, centre: tuple[float, float] = (0.0, 0.0)) -> torch.Tensor:
    """The tilt prior (B,): radians of roll beyond ``tilt_free_roll_deg`` plus of pitch beyond ``tilt_free_pitch_deg``
    from ``centre`` (roll, pitch, rad; :func:`palm_roll_pitch`; SparseDFF's released optimiser has (0, 0))."""
    roll, pitch = palm_roll_pitch(rotation)
    d_roll = torch.remainder(roll - centre[0] + math.pi, 2 * math.pi) - math.pi  # roll wraps at +-180 deg
    return ((d_roll.abs() - math.radians(cfg.tilt_free_roll_deg)).clamp_min(0.0)
            + ((pitch - centre[1]).abs() - math.radians(cfg.tilt_free_pitch_deg)).clamp_min(0.0))


def subsample(points: np.ndarray, n: int) -> np.ndarray:
    """A deterministic, evenly spread subsample of at most ``n`` points (every k-th)."""
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


EnergyFn = Callable[[HandState, "int | None"], tuple[torch.Tensor, dict[str, torch.Tensor]]]
"""(hand state, Adam step, None at the final evaluation) -> (total energy (B,), named terms (B,) each)."""


def optimise_hands(hand: HandModel, init: torch.Tensor, energy_fn: EnergyFn, cfg: OptimConfig) -> OptimResult:
    """Adam with a cosine schedule on a batch of hands; the lowest final energy wins."""
    # pose and joints are separate leaves so the joints can have their own learning rate
    # (Adam is invariant to gradient scale: only the rate changes the step).
    pose = init[:, :9].clone().detach().requires_grad_(True)
    raw_joints = init[:, 9:].clone().detach().requires_grad_(True)
    opt = torch.optim.Adam([{"params": [pose], "lr": cfg.lr}, {"params": [raw_joints], "lr": cfg.lr * cfg.joint_lr_scale}])
    steps = cfg.search_steps
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(steps, 1))
    trajectory, history = [], []
    window = max(1, int(cfg.early_stop_window))
    recent: list[torch.Tensor] = []  # total energies of the last ``window`` + 1 steps, for the early stop
    steps_run = 0
    for step in range(steps):
        opt.zero_grad(set_to_none=True)
        params = torch.cat([pose, raw_joints], dim=1)
        total, _ = energy_fn(hand.forward(params), step)
        if step % cfg.trajectory_every == 0:
            trajectory.append(params.detach().cpu().numpy().copy())
            history.append(total.detach().cpu().tolist())
        if cfg.early_stop_tolerance > 0:
            recent = [*recent[-window:], total.detach()]
            if len(recent) > window and bool(((recent[-1] - recent[0]).abs() <= cfg.early_stop_tolerance).all()):
                break  # every restart has settled: the rest of the schedule would not move them
        steps_run = step + 1
        total.sum().backward()
        with torch.no_grad():  # a non-finite gradient (e.g. a degenerate rotation) must not poison the batch
            for leaf in (pose, raw_joints):
                leaf.grad = torch.nan_to_num(leaf.grad, nan=0.0, posinf=0.0, neginf=0.0)
        opt.step()
        sched.step()
    params = torch.cat([pose, raw_joints], dim=1).detach()
    with torch.no_grad():
        state = hand.forward(params)
        total, terms = energy_fn(state, None)
        total = torch.nan_to_num(total, nan=float("inf"))
    trajectory.append(params.detach().cpu().numpy().copy())
    history.append(total.cpu().tolist())
    result = OptimResult(
        params=params[0].clone(), position=np.zeros(3), rotation=np.eye(3), joints=np.zeros(0), energy=float("inf"),
        terms={}, restart_energies=[float(e) for e in total], best_restart=0, restart_params=params.clone(),
        restart_terms={k: [float(x) for x in v] for k, v in terms.items()}, trajectory=trajectory, energy_history=history,
        steps_run=steps_run)
    return select_restart(hand, result, int(torch.argmin(total)))


def select_restart(hand: HandModel, result: OptimResult, index: int) -> OptimResult:
    """``result`` with restart ``index`` as the winner (the one whose grasp is executed)."""
    params = result.restart_params[index: index + 1]
    pos, rot, joints = hand.unpack(params)
    return dataclasses.replace(
        result,
        params=params[0].clone(),
        position=pos[0].double().cpu().numpy(),
        rotation=_orthonormal(rot[0].double().cpu().numpy()),
        joints=joints[0].double().cpu().numpy(),
        energy=result.restart_energies[index],
        terms={k: v[index] for k, v in result.restart_terms.items()},
        best_restart=index,
    )


def restarts_by_energy(result: OptimResult) -> list[int]:
    """Indices of the restarts with a finite final energy, lowest first (ties by index)."""
    e = np.asarray(result.restart_energies, dtype=np.float64)
    return [int(i) for i in np.argsort(e, kind="stable") if np.isfinite(e[i])]


def _orthonormal(r: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(r)
    return u @ vt


FieldFn = Callable[[torch.Tensor], torch.Tensor]
"""Query points (B, N, 3) -> features (B, N, C), differentiable."""


class CloudDistance:
    """Distance (m) from query points to the nearest point of a cloud (world frame), differentiable in the queries.

    The nearest point is found by a k-d tree without gradients; the distance to it is then recomputed in torch, so
    its gradient is the unit vector from that point (exact wherever the nearest point does not change)."""

    def __init__(self, points: np.ndarray):
        from scipy.spatial import cKDTree

        self.points = np.asarray(points, dtype=np.float64)
        self._tree = cKDTree(self.points)
        self._torch = torch.as_tensor(self.points)

    def __call__(self, queries: torch.Tensor) -> torch.Tensor:
        """(..., 3) world points -> (...) distances (m), in the queries' dtype."""
        flat = queries.reshape(-1, 3)
        _, nearest = self._tree.query(flat.detach().cpu().double().numpy())
        near = self._torch[torch.as_tensor(nearest)].to(device=queries.device, dtype=queries.dtype)
        return (flat - near).norm(dim=-1).reshape(queries.shape[:-1])


def demo_distances(hand: HandModel, demo_points: np.ndarray, position, rotation, joints) -> torch.Tensor:
    """(1, Q) distances (m) of the demo hand's query points to the demo scene's cloud ``demo_points`` (world, m):
    what the free-space term compares a transferred hand's with."""
    params = hand.pack(np.asarray(position)[None], np.asarray(rotation)[None], np.asarray(joints)[None])
    with torch.no_grad():
        return CloudDistance(demo_points)(hand.query_points(hand.forward(params)))


def free_space_term(distances: torch.Tensor, demo: torch.Tensor, slack_m: float) -> torch.Tensor:
    """(B,) the free-space term: metres by which each hand's query points lie farther from the test cloud than the
    demo hand's same points lay from the demo cloud, beyond ``slack_m``, averaged over the points. ``distances``
    (B, Q) and ``demo`` (1, Q), m. One-sided: a hand closer than the demo's pays nothing here (E_pen keeps it out)."""
    return (distances - demo.to(distances.dtype) - slack_m).clamp_min(0.0).mean(dim=-1)


def demo_features(hand: HandModel, demo_field: FieldFn, position, rotation, joints) -> torch.Tensor:
    """(1, Q, C) features of the demo hand's query points in the demo scene's field."""
    params = hand.pack(np.asarray(position)[None], np.asarray(rotation)[None], np.asarray(joints)[None])
    with torch.no_grad():
        return demo_field(hand.query_points(hand.forward(params)))


def table_points(scene_points: np.ndarray, cfg: OptimConfig, half_extent_m: float = 0.5) -> np.ndarray:
    """A grid on the table top (z = 0, world frame) under the cloud's footprint grown by ``table_margin_m``."""
    lo = np.maximum(scene_points[:, :2].min(axis=0) - cfg.table_margin_m, -half_extent_m)
    hi = np.minimum(scene_points[:, :2].max(axis=0) + cfg.table_margin_m, half_extent_m)
    xs = np.arange(lo[0], hi[0] + 1e-9, cfg.table_spacing_m)
    ys = np.arange(lo[1], hi[1] + 1e-9, cfg.table_spacing_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1).astype(np.float32)


def feature_scale(field_fn: FieldFn, points: np.ndarray, pairs: int = 512) -> float:
    """What two unrelated points of a field differ by: the mean per-channel L1 difference of the field's features
    between ``pairs`` pairs of ``points`` (world, m), each point of an evenly spread subsample paired with the one
    half the subsample away. Deterministic (no random draw), and the same rule for every field and backbone."""
    sample = subsample(np.asarray(points, dtype=np.float32), 2 * pairs)
    half = len(sample) // 2
    if half == 0:
        return 1.0
    with torch.no_grad():
        f = field_fn(torch.as_tensor(sample[: 2 * half])[None])[0]
        scale = float((f[:half] - f[half:]).abs().mean())
    return scale if math.isfinite(scale) and scale > 0 else 1.0


def transfer_grasp(hand: HandModel, field_fn: FieldFn, target_features: torch.Tensor, scene_points: np.ndarray,
                   cfg: OptimConfig, generator: torch.Generator, support_points: np.ndarray | None = None,
                   start: torch.Tensor | None = None, demo_rotation: np.ndarray | None = None,
                   demo_distances: torch.Tensor | None = None) -> OptimResult:
    """Optimise hands in a test scene so their query-point features match the demo's (paper Eq. 6-7).

    ``field_fn``: the test scene's feature field; ``target_features``: (1, Q, C)
    from :func:`demo_features`; ``scene_points``: the test scene's cloud (N, 3), world, m;
    ``support_points``: the points the field reads (default: its ``support_points``, else ``scene_points``), where
    :func:`feature_scale` measures the field's scale when ``cfg.normalise_feature_term``; ``start``: hand
    parameters (B, 31) to start from instead of ``cfg.restarts`` random ones (diagnostics: with ``cfg.steps`` 0 the
    result is the energy of those hands); ``demo_rotation``: the demo palm's rotation (3, 3, world), whose roll and
    pitch centre the tilt prior when ``cfg.tilt_centre`` is "demo" (without it: palm-down); ``demo_distances``:
    (1, Q) from :func:`demo_distances`, which the free-space term (``cfg.w_free_space``) compares the hands' with
    (without it the term is off).
    """
    pen = subsample(np.asarray(scene_points, dtype=np.float32), cfg.pen_points)
    if cfg.table_in_pen:
        pen = np.concatenate([pen, table_points(np.asarray(scene_points), cfg)])
    pen_pts = PointBlocks(torch.as_tensor(pen, dtype=hand.dtype, device=hand.device))  # fixed for the whole run
    centre = np.asarray(scene_points, dtype=np.float64).mean(axis=0)
    top_z = float(np.asarray(scene_points, dtype=np.float64)[:, 2].max())
    init = initial_params(hand, centre, cfg, generator, top_z=top_z) if start is None else start.to(hand.dtype)
    target = target_features.to(hand.dtype)
    if support_points is None:  # a FeatureField says which points it reads; a bare function gets the cloud
        support_points = getattr(field_fn, "support_points", scene_points)
    # the scale is the field's own, so a baked field (naf_bench.fields.baked) is measured through its exact one
    scale = feature_scale(getattr(field_fn, "exact_field", field_fn), support_points) if cfg.normalise_feature_term else 1.0

    centre = (0.0, 0.0)
    if cfg.tilt_centre == "demo" and demo_rotation is not None:
        roll, pitch = palm_roll_pitch(torch.as_tensor(np.asarray(demo_rotation, dtype=np.float64))[None])
        centre = (float(roll[0]), float(pitch[0]))

    free_space = None
    if cfg.w_free_space > 0 and demo_distances is not None:
        free_space = CloudDistance(scene_points)

    def energy(state: HandState, step: int | None):
        points = hand.query_points(state)
        exact_points = points
        if step is not None and cfg.query_jitter_m > 0:  # SparseDFF's jitter, halved every step
            sigma = cfg.query_jitter_m * 0.5 ** step
            if sigma > 1e-9:
                points = points + sigma * torch.randn(points.shape, generator=generator, dtype=points.dtype)
        feats = field_fn(points)
        e_feat = (feats - target).abs().mean(dim=(-1, -2)) / scale
        terms = physics_terms(hand, state, pen_pts, cfg)
        terms["feature"] = e_feat
        total = e_feat + cfg.w_pen * terms["pen"] + cfg.w_spen * terms["spen"] + cfg.w_pose * terms["pose"]
        if cfg.w_tilt > 0:
            terms["tilt"] = tilt_prior(state.root_rot, cfg, centre)
            total = total + cfg.w_tilt * terms["tilt"]
        if free_space is not None:  # the hand's own points, not the jittered ones: the term needs no noise
            terms["free_space"] = free_space_term(free_space(exact_points), demo_distances, cfg.free_space_slack_m)
            total = total + cfg.w_free_space * terms["free_space"]
        return total, terms

    return dataclasses.replace(optimise_hands(hand, init, energy, cfg), feature_scale=scale)
