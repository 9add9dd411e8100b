"""Scenes of the paper's experiments: the placement of each layout, as drop poses settled by :class:`~naf_bench.scene.tasks.Task`.

Three layouts (``layout`` in a task file; tasks/README.md documents every field):

- ``single``: the target alone on the table, a yaw within a range around a
  nominal yaw and a few cm of position (paper: "arbitrary z-axis rotations so
  that the hand can grasp it from the top"; the default range keeps the demo
  parts turned towards the arm, whose base is beyond the table's -x edge).
- ``on_support``: a tool lying on a fixed box (role "support"), its handle
  overhanging the box's -x edge so the hand can close around it.
- ``in_context``: the target among 3-6 distractors 10-30 cm away. By default
  (the paper's scenes) every object stands upright in its natural rest pose
  (object frame z up): the target with a heading within a range, the
  distractors with any heading, footprints not overlapping. The harder,
  named variant (``*_toppled`` task files) drops every object from a
  uniformly random orientation (SO(3)) instead.

Every sampler takes an explicit numpy Generator; :meth:`Task.sample_scene`
drops the objects in a private world (real MuJoCo physics, the task's
``settle_time_s`` of simulated time), rejects and redraws a scene in which an
object is not at rest on the table or box, rolled out of the workspace, or
(in context) buried the target's grasp parts, and returns the scene at its
rest poses.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull

from naf_bench.geometry import quat_to_mat, random_quat, yaw_quat
from naf_bench.objects.library import instances_of, load_object
from naf_bench.errors import NafBenchError
from naf_bench.objects.model import ObjectModel, PartMesh
from naf_bench.paths import DEMOS_DIR
from naf_bench.scene.settle import (
    SUPPORT_NAME,
    WORKSPACE_HALF_M,
    object_surface_world,
    part_exposure,
)
from naf_bench.scene.tasks import Task
from naf_bench.scene.world import PlacedObject, Scene, World

LAYOUTS = ("single", "on_support", "in_context")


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


ORIENTATIONS = ("upright", "so3")
"""How an in-context object is released: "upright" (object frame z up, a heading about z) or "so3" (uniformly random)."""


@dataclass(frozen=True)
class InContextPlacement:
    """``layout = "in_context"``: the target among distractors, upright (the paper) or toppled (random SO(3))."""

    target_orientation: str = "upright"
    """"upright": object frame z up, heading (yaw) within ``yaw_nominal_deg +- yaw_range_deg``; "so3": uniformly
    random (the toppled variant)."""
    yaw_nominal_deg: float = 0.0
    """Nominal heading of the upright target about world z (degrees; 0 = object +x along world +x)."""
    yaw_range_deg: float = 30.0
    """Heading drawn uniformly within nominal +- this (degrees; 180 = any heading)."""
    distractor_orientation: str = "upright"
    """"upright": object frame z up with a uniformly random heading; "so3": uniformly random."""
    position_jitter_m: float = 0.03
    """The target's x and y drawn within +- this of the table centre (m)."""
    distractor_categories: tuple[str, ...] = ("box", "can", "bottle", "mug", "ball", "block", "cone")
    """Distractor kinds, drawn uniformly with replacement (each with a random instance)."""
    distractor_count: tuple[int, int] = (3, 6)
    """Least and most distractors (inclusive)."""
    distractor_distance_m: tuple[float, float] = (0.10, 0.30)
    """Horizontal distance of each distractor's drop point from the target's, drawn uniformly (m)."""
    target_clearance_m: float = 0.005
    """Least gap between a distractor's footprint and the target's (m): room for the fingers and thumb."""
    arm_side_clear_deg: float = 0.0
    """No distractor is dropped within this angle of the direction from the target towards the arm's base (world -x),
    where the forearm passes (degrees; 0 = anywhere)."""
    clear_of_demo_grasps: tuple[str, ...] = ()
    """Demos (tasks/demos/<name>.json) whose hand, moved with the target, must have room: no distractor may reach
    within ``hand_clearance_m`` of that hand's palm-to-forearm axis (an experimenter leaves the robot's way free)."""
    hand_clearance_m: float = 0.07
    """Radius of the kept-clear tube around the palm-to-forearm axis of each ``clear_of_demo_grasps`` hand (m)."""
    drop_height_m: tuple[float, float] = (0.002, 0.01)
    """Height of each object's lowest point above the table when released, drawn uniformly (m)."""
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
    settle_time_s: float | None = 1.5
    """Simulated time the sampler lets the dropped objects settle (s)."""

    def draw_scene(self, rng: np.random.Generator) -> Scene:
        """The drop poses of one scene of this layout (settled by :meth:`Task.sample_scene`)."""
        sampler = {"single": _sample_single, "on_support": _sample_on_support, "in_context": _sample_in_context}[self.layout]
        return sampler(self, rng)

    def reject(self, scene: Scene, sim: World) -> str | None:
        """Why a settled scene is unusable (the rest checks of :meth:`Task.reject`, then the layout's own), or None."""
        problem = super().reject(scene, sim)
        if problem is not None:
            return problem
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


FOREARM_LENGTH_M = 0.40
"""Length of the kept-clear axis from the palm back along the hand's -z (fingers +z) through the forearm to the
arm's wrist (m)."""


@functools.lru_cache(maxsize=16)
def demo_hand_in_object_frame(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Palm position (m) and rotation of demo ``name`` in its target's object frame (the demo scene's rest pose)."""
    from naf_bench.scene.tasks import scene_for

    path = DEMOS_DIR / f"{name}.json"
    if not path.is_file():
        raise NafBenchError(f"clear_of_demo_grasps: demo {name!r} has not been synthesised ({path} is missing): "
                            f"run `naf-bench make-demos --only {name}`")
    data = json.loads(path.read_text())
    placed = next(o for o in scene_for(data["task"], int(data["seed"])).objects if o.model.name == data["target"])
    rot = quat_to_mat(np.asarray(placed.quat))
    grasp = data["grasp"]
    return rot.T @ (np.asarray(grasp["position"]) - np.asarray(placed.pos)), rot.T @ np.asarray(grasp["rotation"])


def hand_axes(names, quat, pos) -> list[np.ndarray]:
    """Points (K, 3) every 2 cm along each named demo's palm-to-forearm axis, moved with a target at ``pos``, ``quat``."""
    rot = quat_to_mat(np.asarray(quat))
    axes = []
    for name in names:
        palm, palm_rot = demo_hand_in_object_frame(name)
        start, back = rot @ palm + np.asarray(pos), -(rot @ palm_rot[:, 2])
        axes.append(start + np.linspace(0.0, FOREARM_LENGTH_M, 21)[:, None] * back)
    return axes


def _polygon_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Horizontal distance (m) of each point (K, 2) from a convex polygon (M, 2) (0 inside)."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.clip(((points[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    edge = np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)
    cross = ab[:, 0] * (points[:, None, 1] - a[:, 1]) - ab[:, 1] * (points[:, None, 0] - a[:, 0])
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return np.where(inside, 0.0, edge)


def _in_the_hands_way(model: ObjectModel, quat: np.ndarray, outline: np.ndarray, axes, radius: float) -> bool:
    """Whether an upright object with this footprint comes within ``radius`` of any hand axis point below its top."""
    heights = (model.vertices @ quat_to_mat(quat).T)[:, 2]
    top = float(heights.max() - heights.min())  # standing on the table
    for axis in axes:
        low = axis[axis[:, 2] - radius < top]
        if len(low) and (_polygon_distance(low[:, :2], outline) < radius).any():
            return True
    return False


def _release_quat(orientation: str, yaw_nominal_deg: float, yaw_range_deg: float, rng: np.random.Generator) -> np.ndarray:
    """Release orientation (w, x, y, z) drawn from ``rng``: "upright" turns the object frame about world z by a yaw
    uniform in nominal +- range (deg); "so3" is uniformly random (the same draws as the scenes before upright ones)."""
    if orientation == "so3":
        return random_quat(rng)
    return yaw_quat(np.radians(yaw_nominal_deg + rng.uniform(-yaw_range_deg, yaw_range_deg)))


def _sample_in_context(task: SceneTask, rng: np.random.Generator) -> Scene:
    p: InContextPlacement = task.placement  # type: ignore[assignment]
    target = load_object(task.target_category, int(rng.choice(task.instances)))
    t_quat = _release_quat(p.target_orientation, p.yaw_nominal_deg, p.yaw_range_deg, rng)
    t_xy = rng.uniform(-p.position_jitter_m, p.position_jitter_m, size=2)
    placed = [PlacedObject(target, (float(t_xy[0]), float(t_xy[1]), _drop_z(target, t_quat, rng.uniform(*p.drop_height_m))),
                           tuple(t_quat), role="target")]
    outlines = [_footprint(target, t_quat, t_xy)]
    axes = hand_axes(p.clear_of_demo_grasps, t_quat, (float(t_xy[0]), float(t_xy[1]), _drop_z(target, t_quat, 0.0)))
    n = int(rng.integers(p.distractor_count[0], p.distractor_count[1] + 1))
    for k in range(n):
        cat = str(rng.choice(p.distractor_categories))
        model = load_object(cat, int(rng.choice(instances_of(cat))), name=f"{cat}_{k}")
        quat = _release_quat(p.distractor_orientation, 0.0, 180.0, rng)
        for _ in range(60):
            dist = rng.uniform(*p.distractor_distance_m)
            # azimuth 0 = +x, pi = the arm's side, left out by arm_side_clear_deg either way (0: the plain uniform draw)
            clear = np.radians(p.arm_side_clear_deg)
            azimuth = rng.uniform(0, 2 * np.pi - 2 * clear)
            azimuth = azimuth if azimuth < np.pi - clear else azimuth + 2 * clear
            xy = t_xy + dist * np.array([np.cos(azimuth), np.sin(azimuth)])
            outline = _footprint(model, quat, xy)
            inside = np.all(np.abs(outline) <= WORKSPACE_HALF_M - 0.02)
            gaps = [p.target_clearance_m] + [0.005] * (len(outlines) - 1)
            if (inside and not any(_polygons_overlap(outline, o, gap) for o, gap in zip(outlines, gaps))
                    and not _in_the_hands_way(model, quat, outline, axes, p.hand_clearance_m)):
                break
        else:
            continue  # no room for this one: the rest pose check below still needs >= the least count
        outlines.append(outline)
        pos = (float(xy[0]), float(xy[1]), _drop_z(model, quat, rng.uniform(*p.drop_height_m)))
        placed.append(PlacedObject(model, pos, tuple(quat), role="distractor"))
    return Scene(task.name, tuple(placed), target=target.name, segmentation="ransac")
