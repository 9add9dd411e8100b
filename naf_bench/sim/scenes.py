"""Scenes of the paper's experiments: placement samplers, drop-and-settle, tools on a box, and TOML task files.

Three layouts (``layout`` in a task file; tasks/README.md documents every field):

- ``single``: the target alone on the table, a yaw within a range around a
  nominal yaw and a few cm of position (paper: "arbitrary z-axis rotations so
  that the hand can grasp it from the top"; the default range keeps the demo
  parts turned towards the arm, whose base is beyond the table's -x edge).
- ``on_support``: a tool lying on a fixed box (role "support"), its handle
  overhanging the box's -x edge so the hand can close around it.
- ``in_context``: the target among 3-6 distractors 10-30 cm away, every object
  dropped from a uniformly random orientation (SO(3)).

Every sampler takes an explicit numpy Generator and *settles the scene
itself*: it drops the objects in a private world (real MuJoCo physics, the
task's ``settle_time_s`` of simulated time), rejects and redraws a scene in
which an object is not at rest on the table or box, rolled out of the
workspace, or (in context) buried the target's grasp parts, and returns a
:class:`Scene` whose poses are the rest poses. A world built from it starts at
rest, so :func:`naf_bench.sim.sensing.observe` and the lift test see the same
settled scene.

For later stages: ``scene.target`` names the target object,
``task.target_parts`` lists the parts a demo may target, and
:func:`object_surface_world` gives the target's surface with a part id on
every face in the world frame of a (settled) world.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial import ConvexHull

import naf_bench
from naf_bench.config import CameraConfig, WorldConfig
from naf_bench.errors import NafBenchError
from naf_bench.objects.generator import CATEGORIES
from naf_bench.objects.library import instances_of, labelled_mesh, load_object, part_labels_of
from naf_bench.objects.model import ObjectModel, PartMesh
from naf_bench.objects.parts import PART_NAMES, part_id
from naf_bench.sim.geometry import quat_to_mat, random_quat, yaw_quat
from naf_bench.sim.tasks import Task
from naf_bench.sim.world import PlacedObject, Scene, SimulationError, World, build_world

PACKAGE_TASKS_DIR = Path(naf_bench.__file__).resolve().parents[1] / "tasks"
"""The task files shipped with the package (registered into TASKS on first use)."""
NOT_TASK_FILES = ("experiments.toml",)
"""TOML files of the tasks/ folder that are not task files (the experiments file of naf_bench.eval)."""
LAYOUTS = ("single", "on_support", "in_context")
SUPPORT_NAME = "support_box"
REST_SPEED_M_S = 0.01
"""An object is at rest below this linear speed (m/s) ..."""
REST_SPIN_RAD_S = 0.1
"""... and below this angular speed (rad/s)."""
WORKSPACE_HALF_M = 0.4
"""Settled objects must lie within |x|, |y| <= this (m), inside the cameras' crop."""
EXPOSURE_DIRECTIONS = np.array([[0.0, 0.0, 1.0], [-np.sqrt(0.5), 0.0, np.sqrt(0.5)]])
"""Lines of sight of the exposure test: straight up, and up towards the arm (-x, 45 degrees up)."""


# ---------------------------------------------------------------- randomisation sections of the task files


@dataclass(frozen=True)
class SinglePlacement:
    """``layout = "single"``: the target alone, upright."""

    yaw_nominal_deg: float = 0.0
    """Yaw about world z of the object frame (degrees; 0 = head towards +x)."""
    yaw_range_deg: float = 30.0
    """Yaw drawn uniformly within nominal +- this (degrees; 180 = any yaw)."""
    position_jitter_m: float = 0.03
    """x and y of the object origin drawn uniformly within +- this of the table centre (m)."""


@dataclass(frozen=True)
class SupportPlacement:
    """``layout = "on_support"``: a tool lying on a fixed box, the handle overhanging the box's -x edge."""

    support_size_m: tuple[float, float, float] = (0.16, 0.26, 0.10)
    """Full extents of the box (m), centred on the table centre."""
    yaw_nominal_deg: float = 0.0
    """Yaw of the tool (degrees; 0 = handle pointing to -x, towards the arm)."""
    yaw_range_deg: float = 20.0
    """Yaw drawn within nominal +- this (degrees)."""
    position_jitter_m: float = 0.02
    """The tool's y drawn within +- this of the box centre (m)."""
    handle_overhang_m: tuple[float, float] = (0.08, 0.14)
    """How far the handle end reaches beyond the box's -x edge, drawn uniformly (m); capped so the tool's
    centre of mass stays ``com_margin_m`` inside the edge."""
    com_margin_m: float = 0.03
    """Least distance of the tool's centre of mass inside the box's -x edge (m)."""


@dataclass(frozen=True)
class InContextPlacement:
    """``layout = "in_context"``: the target among distractors, every object dropped from a random orientation."""

    target_orientation: str = "so3"
    """"so3": uniformly random; "yaw": upright with a yaw within ``yaw_nominal_deg +- yaw_range_deg``."""
    yaw_nominal_deg: float = 0.0
    """Nominal yaw when ``target_orientation = "yaw"`` (degrees)."""
    yaw_range_deg: float = 30.0
    """Yaw range when ``target_orientation = "yaw"`` (degrees)."""
    position_jitter_m: float = 0.03
    """The target's x and y drawn within +- this of the table centre (m)."""
    distractor_categories: tuple[str, ...] = ("box", "can", "bottle", "mug", "ball", "block", "cone")
    """Distractor kinds, drawn uniformly with replacement (each with a random instance)."""
    distractor_count: tuple[int, int] = (3, 6)
    """Least and most distractors (inclusive)."""
    distractor_distance_m: tuple[float, float] = (0.10, 0.30)
    """Horizontal distance of each distractor's drop point from the target's, drawn uniformly (m)."""
    drop_height_m: tuple[float, float] = (0.01, 0.04)
    """Height of each object's lowest point above the table when released (m)."""
    min_exposed_fraction: float = 0.25
    """Least area fraction of each grasp part of the target visible straight up or from the arm's side
    after settling; drops that bury a part are redrawn."""
    max_attempts: int = 40
    """Drops tried before the task gives up with an error."""


PLACEMENTS = {"single": SinglePlacement, "on_support": SupportPlacement, "in_context": InContextPlacement}


@dataclass(frozen=True)
class SceneTask(Task):
    """A task read from a TOML file (see tasks/README.md)."""

    layout: str = "single"
    """One of :data:`LAYOUTS`."""
    target_category: str = ""
    """Object category of the target (naf_bench.objects.generator.CATEGORIES)."""
    instances: tuple[int, ...] = (0,)
    """Instances of the category a scene draws its target from, uniformly."""
    placement: SinglePlacement | SupportPlacement | InContextPlacement = field(default_factory=SinglePlacement)
    settle_time_s: float = 1.5
    """Simulated time the sampler lets the dropped objects settle (s)."""
    source: str = ""
    """The task file."""

    def sample_scene(self, rng: np.random.Generator, world: WorldConfig | None = None) -> Scene:
        """A settled scene; ``world`` gives the physics (default :class:`WorldConfig`)."""
        world = WorldConfig() if world is None else world
        sampler = {"single": _sample_single, "on_support": _sample_on_support, "in_context": _sample_in_context}[self.layout]
        p = self.placement
        attempts = p.max_attempts if isinstance(p, InContextPlacement) else 10
        reasons: dict[str, int] = {}
        for _ in range(attempts):
            scene = sampler(self, rng)
            try:
                settled, sim = settle_scene(scene, world, self.settle_time_s)
            except SimulationError as exc:
                reasons[str(exc)] = reasons.get(str(exc), 0) + 1
                continue
            problem = self._reject(settled, sim)
            if problem is None:
                return settled
            reasons[problem] = reasons.get(problem, 0) + 1
        tally = "; ".join(f"{k} ({n}x)" for k, n in sorted(reasons.items()))
        raise NafBenchError(f"task {self.name!r} ({self.source}): no acceptable scene in {attempts} drops: {tally}")

    def _reject(self, scene: Scene, sim: World) -> str | None:
        """Why a settled scene is unusable, or None."""
        for name, state in rest_report(sim).items():
            if not state.supported:
                return f"{name} not resting on the table or box"
            if state.speed_m_s > REST_SPEED_M_S or state.spin_rad_s > REST_SPIN_RAD_S:
                return f"{name} still moving"
            if max(abs(state.position[0]), abs(state.position[1])) > WORKSPACE_HALF_M:
                return f"{name} left the workspace"
        p = self.placement
        if isinstance(p, SupportPlacement):
            handle_end = object_surface_world(sim, scene.target)[0][:, 0].min()
            if handle_end > -p.support_size_m[0] / 2 - 0.03:
                return "the handle no longer overhangs the box"
        if isinstance(p, InContextPlacement):
            if sum(o.role == "distractor" for o in scene.objects) < p.distractor_count[0]:
                return "no room for the least number of distractors"
            target_xy = np.asarray(sim.object_pose(scene.target)[0][:2])
            for placed in scene.objects:
                gap = np.linalg.norm(np.asarray(placed.pos[:2]) - target_xy)
                if placed.role == "distractor" and gap > p.distractor_distance_m[1] + 0.05:
                    return f"{placed.model.name} rolled away from the target"
            exposed = part_exposure(sim, scene.target, self.target_parts)
            for label, fraction in exposed.items():
                if fraction < p.min_exposed_fraction:
                    return f"target part {label} buried"
        return None


# ---------------------------------------------------------------- samplers (unsettled drop poses)


def _drop_z(model: ObjectModel, quat: np.ndarray, clearance_m: float, floor_z: float = 0.0) -> float:
    """Height of the object origin that puts its lowest point ``clearance_m`` above ``floor_z``."""
    lowest = float((model.vertices @ quat_to_mat(quat).T)[:, 2].min())
    return floor_z + clearance_m - lowest


def _sample_single(task: SceneTask, rng: np.random.Generator) -> Scene:
    p: SinglePlacement = task.placement  # type: ignore[assignment]
    model = load_object(task.target_category, int(rng.choice(task.instances)))
    yaw = np.radians(p.yaw_nominal_deg + rng.uniform(-p.yaw_range_deg, p.yaw_range_deg))
    x, y = rng.uniform(-p.position_jitter_m, p.position_jitter_m, size=2)
    quat = yaw_quat(yaw)
    pos = (float(x), float(y), _drop_z(model, quat, 0.002))
    return Scene(task.name, (PlacedObject(model, pos, tuple(quat), role="target"),), target=model.name, segmentation="simulator")


def support_box(size_m) -> ObjectModel:
    """The fixed box tools rest on: one "support" part, centred on its origin (m)."""
    import trimesh

    mesh = trimesh.creation.box(extents=size_m)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    part = PartMesh("support", verts, np.asarray(mesh.faces, dtype=np.int32), (0.70, 0.60, 0.45, 1.0))
    return ObjectModel(name=SUPPORT_NAME, category="support_box", parts=(part,), collision=(verts,), mass_kg=1.0)


def hull_centre_of_mass(model: ObjectModel) -> np.ndarray:
    """Centre of mass (object frame, m) of the collision pieces with uniform density, as the world assigns mass."""
    centres, volumes = [], []
    for verts in model.collision:
        hull = ConvexHull(verts)
        tets = verts[hull.simplices]  # (T, 3, 3) triangles; cone each to the hull centroid
        apex = verts.mean(axis=0)
        vol = np.abs(np.einsum("ij,ij->i", tets[:, 0] - apex, np.cross(tets[:, 1] - apex, tets[:, 2] - apex))) / 6
        cent = (tets.sum(axis=1) + apex) / 4
        centres.append((vol[:, None] * cent).sum(axis=0) / vol.sum())
        volumes.append(vol.sum())
    volumes = np.asarray(volumes)
    return (np.asarray(centres) * volumes[:, None]).sum(axis=0) / volumes.sum()


def _sample_on_support(task: SceneTask, rng: np.random.Generator) -> Scene:
    p: SupportPlacement = task.placement  # type: ignore[assignment]
    box = support_box(p.support_size_m)
    sx, _, sz = p.support_size_m
    tool = load_object(task.target_category, int(rng.choice(task.instances)))
    quat = yaw_quat(np.radians(p.yaw_nominal_deg + rng.uniform(-p.yaw_range_deg, p.yaw_range_deg)))
    rot = quat_to_mat(quat)
    verts = tool.vertices @ rot.T
    com = rot @ hull_centre_of_mass(tool)
    box_left = -sx / 2
    most = com[0] - verts[:, 0].min() - p.com_margin_m  # longest overhang that keeps the COM over the box
    overhang = min(rng.uniform(*p.handle_overhang_m), most)
    x = box_left - overhang - verts[:, 0].min()
    y = rng.uniform(-p.position_jitter_m, p.position_jitter_m) - com[1]
    pos = (float(x), float(y), _drop_z(tool, quat, 0.002, floor_z=sz))
    objects = (
        PlacedObject(box, (0.0, 0.0, sz / 2), fixed=True, role="support"),
        PlacedObject(tool, pos, tuple(quat), role="target"),
    )
    return Scene(task.name, objects, target=tool.name, segmentation="simulator")


def _footprint(model: ObjectModel, quat: np.ndarray, xy) -> np.ndarray:
    """Convex outline (K, 2) of the object's vertical projection at ``xy`` (m)."""
    pts = (model.vertices @ quat_to_mat(quat).T)[:, :2] + np.asarray(xy)
    return pts[ConvexHull(pts).vertices]


def _polygons_overlap(a: np.ndarray, b: np.ndarray, margin: float) -> bool:
    """Separating-axis test of two convex polygons grown by ``margin`` (m)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        pa, pb = a @ normals.T, b @ normals.T
        if np.any((pa.max(axis=0) + margin < pb.min(axis=0)) | (pb.max(axis=0) + margin < pa.min(axis=0))):
            return False
    return True


def _sample_in_context(task: SceneTask, rng: np.random.Generator) -> Scene:
    p: InContextPlacement = task.placement  # type: ignore[assignment]
    target = load_object(task.target_category, int(rng.choice(task.instances)))
    if p.target_orientation == "so3":
        t_quat = random_quat(rng)
    else:
        t_quat = yaw_quat(np.radians(p.yaw_nominal_deg + rng.uniform(-p.yaw_range_deg, p.yaw_range_deg)))
    t_xy = rng.uniform(-p.position_jitter_m, p.position_jitter_m, size=2)
    placed = [PlacedObject(target, (float(t_xy[0]), float(t_xy[1]), _drop_z(target, t_quat, rng.uniform(*p.drop_height_m))),
                           tuple(t_quat), role="target")]
    outlines = [_footprint(target, t_quat, t_xy)]
    n = int(rng.integers(p.distractor_count[0], p.distractor_count[1] + 1))
    for k in range(n):
        cat = str(rng.choice(p.distractor_categories))
        model = load_object(cat, int(rng.choice(instances_of(cat))), name=f"{cat}_{k}")
        quat = random_quat(rng)
        for _ in range(60):
            dist = rng.uniform(*p.distractor_distance_m)
            azimuth = rng.uniform(0, 2 * np.pi)
            xy = t_xy + dist * np.array([np.cos(azimuth), np.sin(azimuth)])
            outline = _footprint(model, quat, xy)
            inside = np.all(np.abs(outline) <= WORKSPACE_HALF_M - 0.02)
            if inside and not any(_polygons_overlap(outline, o, 0.005) for o in outlines):
                break
        else:
            continue  # no room for this one: the rest pose check below still needs >= the least count
        outlines.append(outline)
        pos = (float(xy[0]), float(xy[1]), _drop_z(model, quat, rng.uniform(*p.drop_height_m)))
        placed.append(PlacedObject(model, pos, tuple(quat), role="distractor"))
    return Scene(task.name, tuple(placed), target=target.name, segmentation="ransac")


# ---------------------------------------------------------------- physics: settle, rest, exposure


def settle_scene(scene: Scene, world: WorldConfig, duration_s: float) -> tuple[Scene, World]:
    """Drop ``scene`` in a private world for ``duration_s`` (s); the scene at its rest poses and that world."""
    sim = build_world(scene, world, CameraConfig())
    sim.settle(duration_s)
    objects = []
    for placed in scene.objects:
        if placed.fixed:
            objects.append(placed)
            continue
        pos, quat = sim.object_pose(placed.model.name)
        quat = quat / np.linalg.norm(quat)
        objects.append(dataclasses.replace(placed, pos=tuple(float(c) for c in pos), quat=tuple(float(c) for c in quat)))
    return dataclasses.replace(scene, objects=tuple(objects)), sim


@dataclass(frozen=True)
class RestState:
    """How one free object sits in a world."""

    position: np.ndarray
    """World position of the object origin (m)."""
    speed_m_s: float
    spin_rad_s: float
    supported: bool
    """In contact with the table or the support box."""


def rest_report(world: World) -> dict[str, RestState]:
    """The rest state of every free object of ``world`` (by object name)."""
    model, data = world.model, world.data
    table = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")}
    support_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, SUPPORT_NAME)
    touching: set[int] = set()
    for c in data.contact[: data.ncon]:
        b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
        if c.geom1 in table or (support_body >= 0 and b1 == support_body):
            touching.add(b2)
        if c.geom2 in table or (support_body >= 0 and b2 == support_body):
            touching.add(b1)
    report = {}
    for placed in world.scene.objects:
        if placed.fixed:
            continue
        name = placed.model.name
        joint = model.joint(f"{name}/free")
        qvel = data.qvel[joint.dofadr[0]: joint.dofadr[0] + 6]
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        report[name] = RestState(data.body(name).xpos.copy(), float(np.linalg.norm(qvel[:3])),
                                 float(np.linalg.norm(qvel[3:])), body in touching)
    return report


def object_surface_world(world: World, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface of object ``name`` in the world frame at the world's current state.

    Returns vertices (V, 3) in m, faces (F, 3) int32 and each face's part id
    (F,) int16 (index into :data:`naf_bench.objects.parts.PART_NAMES`).
    """
    model = next((p.model for p in world.scene.objects if p.model.name == name), None)
    if model is None:
        raise KeyError(f"no object {name!r} in scene {world.scene.name!r}")
    verts, faces, ids = labelled_mesh(model)
    pos, quat = world.object_pose(name)
    return verts @ quat_to_mat(quat).T + pos, faces, ids


def part_exposure(world: World, name: str, labels, max_faces: int = 400) -> dict[str, float]:
    """Area fraction of each part of object ``name`` with a clear line of sight up or towards the arm.

    A face counts when, for one of :data:`EXPOSURE_DIRECTIONS`, it faces that
    way (normal . direction > 0.2) and a ray from 2 mm above it meets no
    visual geom (other objects, the object itself, the table).
    """
    verts, faces, ids = object_surface_world(world, name)
    tri = verts[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    areas = np.linalg.norm(normals, axis=1) / 2
    normals /= np.maximum(2 * areas[:, None], 1e-15)
    centres = tri.mean(axis=1)
    groups = np.zeros(6, dtype=np.uint8)
    groups[0] = groups[1] = 1  # table and object visuals
    geom_id = np.zeros(1, dtype=np.int32)
    result = {}
    for label in labels:
        sel = np.flatnonzero(ids == part_id(label))
        if len(sel) == 0:
            result[label] = 0.0
            continue
        sel = sel[:: max(1, len(sel) // max_faces)]
        exposed = np.zeros(len(sel), dtype=bool)
        for k, f in enumerate(sel):
            for direction in EXPOSURE_DIRECTIONS:
                if normals[f] @ direction <= 0.2:
                    continue
                start = centres[f] + 0.002 * normals[f]
                if mujoco.mj_ray(world.model, world.data, start, direction, groups, 1, -1, geom_id) < 0:
                    exposed[k] = True
                    break
        result[label] = float(areas[sel][exposed].sum() / areas[sel].sum())
    return result


# ---------------------------------------------------------------- task files


def _fail(path: Path, where: str, message: str) -> NafBenchError:
    return NafBenchError(f"task file {path}: field {where!r}: {message}")


def _coerce(value, kind, path: Path, where: str):
    """``value`` from TOML as the annotated ``kind`` (float, int, str, tuple[...]), or a NafBenchError naming the field."""
    origin = typing.get_origin(kind)
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, list):
            raise _fail(path, where, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], path, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise _fail(path, where, f"expected {len(args)} values, got {len(value)}")
        return tuple(_coerce(v, a, path, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise _fail(path, where, f"expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, where, f"expected an integer, got {value!r}")
        return int(value)
    if kind is str:
        if not isinstance(value, str):
            raise _fail(path, where, f"expected a string, got {value!r}")
        return value
    raise TypeError(f"unsupported field type {kind}")  # a bug in this module, not in the file


def _section(cls, table, path: Path, section: str):
    """A dataclass of type ``cls`` from a TOML table; unknown keys and bad values name the field."""
    if not isinstance(table, dict):
        raise _fail(path, section, "expected a table")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in names:
            raise _fail(path, f"{section}.{key}", f"unknown field; allowed: {', '.join(names)}")
    return cls(**{k: _coerce(v, hints[k], path, f"{section}.{k}") for k, v in table.items()})


def _check_range(path, where, pair, low=0.0):
    if pair[0] < low or pair[1] < pair[0]:
        raise _fail(path, where, f"expected [min, max] with {low} <= min <= max, got {list(pair)}")


def _check_placement(path: Path, p, parts_needed) -> None:
    sec = "randomisation"
    if getattr(p, "yaw_range_deg", 0.0) < 0 or getattr(p, "yaw_range_deg", 0.0) > 180:
        raise _fail(path, f"{sec}.yaw_range_deg", f"expected 0..180 degrees, got {p.yaw_range_deg}")
    if not 0 <= p.position_jitter_m <= 0.15:
        raise _fail(path, f"{sec}.position_jitter_m", f"expected 0..0.15 m, got {p.position_jitter_m}")
    if isinstance(p, SupportPlacement):
        if min(p.support_size_m) <= 0.02 or max(p.support_size_m) > 0.6:
            raise _fail(path, f"{sec}.support_size_m", f"expected extents in (0.02, 0.6] m, got {list(p.support_size_m)}")
        _check_range(path, f"{sec}.handle_overhang_m", p.handle_overhang_m)
    if isinstance(p, InContextPlacement):
        if p.target_orientation not in ("so3", "yaw"):
            raise _fail(path, f"{sec}.target_orientation", f"expected 'so3' or 'yaw', got {p.target_orientation!r}")
        for cat in p.distractor_categories:
            if cat not in CATEGORIES or CATEGORIES.get(cat).kind != "distractor":
                valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind == "distractor"]
                raise _fail(path, f"{sec}.distractor_categories", f"{cat!r} is not a distractor; valid: {', '.join(valid)}")
        if not p.distractor_categories:
            raise _fail(path, f"{sec}.distractor_categories", "needs at least one category")
        if p.distractor_count[0] < 0 or p.distractor_count[1] < p.distractor_count[0] or p.distractor_count[1] > 10:
            raise _fail(path, f"{sec}.distractor_count", f"expected [min, max] with 0 <= min <= max <= 10, got {list(p.distractor_count)}")
        _check_range(path, f"{sec}.distractor_distance_m", p.distractor_distance_m, low=0.0)
        _check_range(path, f"{sec}.drop_height_m", p.drop_height_m, low=0.0)
        if not 0 <= p.min_exposed_fraction <= 1:
            raise _fail(path, f"{sec}.min_exposed_fraction", f"expected 0..1, got {p.min_exposed_fraction}")
        if p.max_attempts < 1:
            raise _fail(path, f"{sec}.max_attempts", f"expected >= 1, got {p.max_attempts}")


TOP_LEVEL_KEYS = ("description", "layout", "settle_time_s", "target", "randomisation", "success")


def _describe_randomisation(layout: str, p) -> str:
    if isinstance(p, SinglePlacement):
        return (f"Yaw uniform in {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg; x, y uniform within "
                f"+- {p.position_jitter_m * 100:g} cm of the table centre; dropped 2 mm and settled.")
    if isinstance(p, SupportPlacement):
        return (f"Tool on a fixed {p.support_size_m[0] * 100:g} x {p.support_size_m[1] * 100:g} x {p.support_size_m[2] * 100:g} cm box; "
                f"yaw {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg (0 = handle to -x); handle overhanging the box's -x edge by "
                f"{p.handle_overhang_m[0] * 100:g}-{p.handle_overhang_m[1] * 100:g} cm (COM >= {p.com_margin_m * 100:g} cm inside); "
                f"y within +- {p.position_jitter_m * 100:g} cm.")
    orient = "uniform on SO(3)" if p.target_orientation == "so3" else f"yaw {p.yaw_nominal_deg:g} +- {p.yaw_range_deg:g} deg"
    return (f"Target within +- {p.position_jitter_m * 100:g} cm of the centre, orientation {orient}; "
            f"{p.distractor_count[0]}-{p.distractor_count[1]} distractors ({', '.join(p.distractor_categories)}) "
            f"{p.distractor_distance_m[0] * 100:g}-{p.distractor_distance_m[1] * 100:g} cm away, uniform on SO(3); all dropped "
            f"from {p.drop_height_m[0] * 100:g}-{p.drop_height_m[1] * 100:g} cm and settled; redrawn unless >= "
            f"{p.min_exposed_fraction * 100:g}% of each grasp part is visible from above or the arm's side.")


def load_task_file(path: str | Path) -> SceneTask:
    """Parse and validate one task file; any problem raises :class:`NafBenchError` naming the file and field."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as exc:
        raise NafBenchError(f"task file {path}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise NafBenchError(f"task file {path}: not valid TOML ({exc})") from None
    for key in doc:
        if key not in TOP_LEVEL_KEYS:
            raise _fail(path, key, f"unknown field; allowed: {', '.join(TOP_LEVEL_KEYS)}")
    for key in ("description", "layout", "target", "success"):
        if key not in doc:
            raise _fail(path, key, "missing (required)")
    description = _coerce(doc["description"], str, path, "description")
    layout = _coerce(doc["layout"], str, path, "layout")
    if layout not in LAYOUTS:
        raise _fail(path, "layout", f"expected one of {', '.join(LAYOUTS)}, got {layout!r}")
    settle = _coerce(doc.get("settle_time_s", 1.5), float, path, "settle_time_s")
    if not 0.2 <= settle <= 2.0:
        raise _fail(path, "settle_time_s", f"expected 0.2..2.0 s, got {settle}")

    target = doc["target"]
    if not isinstance(target, dict):
        raise _fail(path, "target", "expected a table")
    for key in target:
        if key not in ("category", "instances"):
            raise _fail(path, f"target.{key}", "unknown field; allowed: category, instances")
    if "category" not in target:
        raise _fail(path, "target.category", "missing (required)")
    category = _coerce(target["category"], str, path, "target.category")
    if category not in CATEGORIES or CATEGORIES.get(category).kind == "distractor":
        valid = [c for c in CATEGORIES.names() if CATEGORIES.get(c).kind != "distractor"]
        raise _fail(path, "target.category", f"unknown target category {category!r}; valid: {', '.join(valid)}")
    instances = _coerce(target.get("instances", [0]), tuple[int, ...], path, "target.instances")
    available = instances_of(category)
    if not instances or any(i not in available for i in instances):
        raise _fail(path, "target.instances", f"expected a non-empty list from {available}, got {list(instances)}")
    if layout == "on_support" and CATEGORIES.get(category).kind != "tool":
        raise _fail(path, "layout", f"'on_support' is for tools; {category!r} is a {CATEGORIES.get(category).kind}")

    placement = _section(PLACEMENTS[layout], doc.get("randomisation", {}), path, "randomisation")

    success = doc["success"]
    if not isinstance(success, dict):
        raise _fail(path, "success", "expected a table")
    for key in success:
        if key not in ("target_parts", "description"):
            raise _fail(path, f"success.{key}", "unknown field; allowed: target_parts, description")
    if "target_parts" not in success:
        raise _fail(path, "success.target_parts", "missing (required)")
    parts = _coerce(success["target_parts"], tuple[str, ...], path, "success.target_parts")
    if not parts:
        raise _fail(path, "success.target_parts", "needs at least one part")
    for inst in instances:
        have = part_labels_of(category, inst)
        for label in parts:
            if label not in have:
                raise _fail(path, "success.target_parts", f"{category} instance {inst} has no part {label!r}; its parts: {', '.join(have)}")
    _check_placement(path, placement, parts)
    success_text = _coerce(success.get("description", ""), str, path, "success.description") or (
        f"Lift test (DESIGN.md section 4): the {category} lifted and held, and most hand contact on the demo's part "
        f"(one of: {', '.join(parts)}).")
    return SceneTask(
        name=path.stem,
        description=description,
        randomisation=_describe_randomisation(layout, placement),
        success=success_text,
        target_parts=parts,
        layout=layout,
        target_category=category,
        instances=instances,
        placement=placement,
        settle_time_s=settle,
        source=str(path),
    )


def load_task_folder(folder: str | Path) -> list[SceneTask]:
    """Every ``*.toml`` of ``folder`` (sorted) but :data:`NOT_TASK_FILES`, parsed; task names are the file stems."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NafBenchError(f"task folder {folder} does not exist")
    return [load_task_file(p) for p in sorted(folder.glob("*.toml")) if p.name not in NOT_TASK_FILES]


def register_package_tasks(registry) -> None:
    """Register the package's own task files into ``registry`` (called by TASKS on first use)."""
    for task in load_task_folder(PACKAGE_TASKS_DIR):
        registry.add(task.name, task)


# ---------------------------------------------------------------- pictures


def _view_camera(world: World, azimuth_deg: float, elevation_deg: float) -> mujoco.MjvCamera:
    pts = np.concatenate([object_surface_world(world, p.model.name)[0] for p in world.scene.objects])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (lo + hi) / 2
    cam.distance = max(float(np.linalg.norm(hi - lo)) * 1.35, 0.35)
    cam.azimuth, cam.elevation = azimuth_deg, elevation_deg
    return cam


def render_views(world: World, width: int = 400, height: int = 300, azimuth_deg: float = 25.0,
                 elevation_deg: float = -35.0) -> tuple[np.ndarray, np.ndarray]:
    """RGB and part-coloured images (H, W, 3) of a world from a free camera.

    Azimuth 0 looks along +x, i.e. from the arm's side of the table. In the
    part image each object part has its vocabulary colour (distractors grey),
    the table is dark.
    """
    from naf_bench.objects.gallery import part_colour

    cam = _view_camera(world, azimuth_deg, elevation_deg)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0] = option.geomgroup[1] = 1
    palette = np.array([part_colour(name)[:3] for name in PART_NAMES]) * 255
    with mujoco.Renderer(world.model, height, width) as r:
        r.update_scene(world.data, camera=cam, scene_option=option)
        rgb = r.render().copy()
        r.enable_segmentation_rendering()
        r.update_scene(world.data, camera=cam, scene_option=option)
        seg = r.render()
    geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
    obj = np.where(geom >= 0, world.geom_object_id[np.clip(geom, 0, None)], -1)
    part = np.where(geom >= 0, world.geom_part_id[np.clip(geom, 0, None)], 0)
    parts = np.full(rgb.shape, 255, dtype=np.uint8)
    parts[obj == 0] = (70, 70, 75)
    parts[obj > 0] = palette[part[obj > 0]].astype(np.uint8)
    return rgb, parts


def scene_picture_png(panels: list[tuple[str, World]], title: str = "") -> bytes:
    """PNG: per panel a caption, the RGB view from the arm's side and the part-coloured view."""
    from naf_bench.viz import _figure, figure_png_bytes

    plt = _figure()
    fig, axes = plt.subplots(2, len(panels), figsize=(3.4 * len(panels) + 0.4, 5.6), dpi=100, squeeze=False)
    for col, (caption, world) in enumerate(panels):
        rgb, parts = render_views(world)
        for row, img in enumerate((rgb, parts)):
            ax = axes[row, col]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
        axes[0, col].set_title(caption, fontsize=9)
    axes[0, 0].set_ylabel("RGB (camera on the arm's side, -x)", fontsize=8)
    axes[1, 0].set_ylabel("parts in vocabulary colours, distractors grey", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return figure_png_bytes(fig)
