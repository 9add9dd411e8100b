"""What the lift test and the gym env measure in a robot world: hand and table contacts, the part a contact
touches, and the majority-on-part rule of semantic success.

World frame: z up, origin at the table-top centre (m). Object ids are those of
:attr:`naf_bench.scene.world.World.geom_object_id` (scene objects from 1,
:data:`~naf_bench.scene.world.TABLE_OBJECT_ID` the table, -1 the robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from naf_bench.errors import NafBenchError
from naf_bench.hand.constants import PREFIX
from naf_bench.objects.library import labelled_mesh
from naf_bench.objects.model import ObjectModel
from naf_bench.objects.parts import PART_NAMES
from naf_bench.scene.world import TABLE_OBJECT_ID, World


def hand_geom_mask(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: the geom belongs to a Shadow Hand body (name prefix :data:`~naf_bench.hand.constants.PREFIX`)."""
    body_is_hand = np.array([model.body(b).name.startswith(PREFIX) for b in range(model.nbody)])
    return body_is_hand[model.geom_bodyid]


def in_body_frame(data: mujoco.MjData, body: int, points_world: np.ndarray) -> np.ndarray:
    """World points (N, 3) or one point (3,) (m) expressed in the frame of body ``body``."""
    return (points_world - data.xpos[body]) @ data.xmat[body].reshape(3, 3)


@dataclass(frozen=True)
class Contacts:
    """The hand's contacts with scene objects and the objects touching the table, at one instant."""

    hand_object: np.ndarray
    """(N,) int: object id touched by each hand-object contact."""
    hand_points: np.ndarray
    """(N, 3) contact points, world frame (m)."""
    hand_forces: np.ndarray
    """(N,) normal force magnitude of each contact (N)."""
    on_table: frozenset[int]
    """Ids of the objects touching the table."""

    @property
    def in_hand(self) -> set[int]:
        """Ids of the objects the hand touches."""
        return set(self.hand_object.tolist())

    def of_object(self, object_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Points (M, 3; world, m) and normal forces (M,; N) of the hand's contacts with one object."""
        mask = self.hand_object == object_id
        return self.hand_points[mask], self.hand_forces[mask]


class ContactSensor:
    """Classifies the contacts of a world with the robot attached (see :func:`naf_bench.robot.model.robot_attacher`)."""

    def __init__(self, world: World):
        self.world = world
        self.hand_geom = hand_geom_mask(world.model)
        """(ngeom,) bool: hand geoms."""
        self.table_geom = world.model.geom("table").id
        self.object_of_geom = world.geom_object_id

    def contacts(self) -> Contacts:
        """Hand-object contacts (object, point, normal force) and table-object contacts of the world's current state."""
        m, d = self.world.model, self.world.data
        hand_object, points, forces = [], [], []
        on_table = set()
        force = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            o1, o2 = int(self.object_of_geom[g1]), int(self.object_of_geom[g2])
            if g1 == self.table_geom and o2 > TABLE_OBJECT_ID:
                on_table.add(o2)
            elif g2 == self.table_geom and o1 > TABLE_OBJECT_ID:
                on_table.add(o1)
            elif self.hand_geom[g1] and o2 > TABLE_OBJECT_ID or self.hand_geom[g2] and o1 > TABLE_OBJECT_ID:
                mujoco.mj_contactForce(m, d, i, force)
                hand_object.append(o2 if self.hand_geom[g1] else o1)
                points.append(c.pos.copy())
                forces.append(float(abs(force[0])))
        return Contacts(np.array(hand_object, dtype=np.int64), np.array(points, dtype=np.float64).reshape(-1, 3),
                        np.array(forces, dtype=np.float64), frozenset(on_table))

    def deepest_penetration(self, geoms: np.ndarray | None = None) -> tuple[float, str]:
        """Deepest contact of a geom in ``geoms`` ((ngeom,) bool; default the hand's) with an object or the table
        (m, >= 0), and the name of the geom it enters."""
        m, d = self.world.model, self.world.data
        mine = self.hand_geom if geoms is None else geoms
        deepest, what = 0.0, ""
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if mine[g1] != mine[g2] and -c.dist > deepest:
                other = g2 if mine[g1] else g1
                if self.object_of_geom[other] >= TABLE_OBJECT_ID:
                    deepest, what = float(-c.dist), m.geom(other).name
        return deepest, what


def robot_geom_mask(model: mujoco.MjModel, prefixes: tuple[str, ...]) -> np.ndarray:
    """(ngeom,) bool: the geom's body name starts with one of ``prefixes`` (the hand's "robot0:", the arm's "ur10e/")."""
    body = np.array([model.body(b).name.startswith(prefixes) for b in range(model.nbody)])
    return body[model.geom_bodyid]


def tilt_and_shift(rot_start: np.ndarray, pos_start: np.ndarray, rot_now: np.ndarray, pos_now: np.ndarray) -> tuple[float, float]:
    """How far a body tipped (deg: angle its rotation since the start turned world z; a spin about z is 0) and moved
    (m: its centre of mass, world frame) between two poses (3x3 rotations, positions in m)."""
    r = rot_now @ rot_start.T
    return float(np.degrees(np.arccos(np.clip(r[2, 2], -1.0, 1.0)))), float(np.linalg.norm(pos_now - pos_start))


class PartLookup:
    """Part id (index into :data:`~naf_bench.objects.parts.PART_NAMES`) of the nearest labelled surface point of
    an object, for points in the object frame (m)."""

    def __init__(self, model: ObjectModel):
        verts, faces, ids = labelled_mesh(model)
        tri = verts[faces]
        # face centroids and the three vertices of each face carry its label
        points = np.concatenate([tri.mean(axis=1), tri[:, 0], tri[:, 1], tri[:, 2]])
        self.labels = np.concatenate([ids] * 4)
        self.tree = cKDTree(points)

    def __call__(self, points_object: np.ndarray) -> np.ndarray:
        if len(points_object) == 0:
            return np.zeros(0, dtype=np.int16)
        _, idx = self.tree.query(points_object)
        return self.labels[idx]

    def of_world_points(self, data: mujoco.MjData, body: int, points_world: np.ndarray) -> np.ndarray:
        """Part ids of world points (N, 3; m) on the object whose body is ``body``, at the data's current pose."""
        return self(in_body_frame(data, body, points_world))


def part_ids(names, what: str) -> np.ndarray:
    """Sorted part ids of part ``names``; raises unless they are a non-empty set of known part names."""
    names = tuple(names)
    unknown = [p for p in names if p not in PART_NAMES]
    if unknown or not names:
        raise NafBenchError(f"{what} {list(names)} must be non-empty names from: {', '.join(PART_NAMES)}")
    return np.array(sorted({PART_NAMES.index(p) for p in names}), dtype=np.int64)


def counts_by_part(part_counts: np.ndarray) -> dict[str, int]:
    """Non-zero contact counts by part name, from counts indexed by part id."""
    return {PART_NAMES[i]: int(c) for i, c in enumerate(part_counts) if c}


def majority_on_parts(part_counts: np.ndarray, target_part_ids: np.ndarray) -> tuple[int, int, bool]:
    """(contacts on the target parts, all contacts, semantic success: more than half are on the target parts)."""
    total = int(part_counts.sum())
    on_target = int(part_counts[target_part_ids].sum())
    return on_target, total, total > 0 and on_target > total / 2
