"""Physics of a scene before any robot: drop and settle, rest states, surfaces in the world frame, exposure of parts.

World frame: z up, origin at the centre of the table top (m).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from naf_bench.config import CameraConfig, WorldConfig
from naf_bench.geometry import quat_to_mat
from naf_bench.objects.library import labelled_mesh
from naf_bench.objects.parts import part_id
from naf_bench.scene.world import Scene, World, build_world

SUPPORT_NAME = "support_box"
"""Name of the fixed box tools rest on (the only object an object may rest on besides the table)."""
REST_SPEED_M_S = 0.01
"""An object is at rest below this linear speed (m/s) ..."""
REST_SPIN_RAD_S = 0.1
"""... and below this angular speed (rad/s)."""
WORKSPACE_HALF_M = 0.4
"""Settled objects must lie within |x|, |y| <= this (m), inside the cameras' crop."""
EXPOSURE_DIRECTIONS = np.array([[0.0, 0.0, 1.0], [-np.sqrt(0.5), 0.0, np.sqrt(0.5)]])
"""Lines of sight of the exposure test: straight up, and up towards the arm (-x, 45 degrees up)."""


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
