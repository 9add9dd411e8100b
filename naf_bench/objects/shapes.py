"""Convex building blocks of the procedural objects, each carrying a semantic part label.

Every solid is the convex hull of a point set (spheres, round cones, rounded
boxes, cylinders), so one rule turns any of them into a manifold3d solid.
Coordinates are in the object frame (m). A :class:`LabelSplit` lets one solid
carry two labels by face orientation (an animal's trunk is "back" on top and
"belly" underneath), so part boundaries follow the surface, not the solids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

TARGET_EDGE_M = 0.006
"""Aimed-for edge length of the sphere tessellations (m): a few thousand faces a toy."""


@dataclass(frozen=True)
class LabelSplit:
    """Faces of a solid whose outward unit normal n has ``n . axis >= min_cos`` get ``label`` instead."""

    axis: tuple[float, float, float]
    min_cos: float
    label: str


@dataclass(frozen=True)
class Solid:
    """A labelled convex solid: the hull of :meth:`points` (object frame, m)."""

    label: str
    split: LabelSplit | None = None

    def points(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


def _sphere_points(radius: float) -> np.ndarray:
    """Unit-sphere points of an icosphere fine enough for ``radius`` (m), scaled to it."""
    subdivisions = int(np.clip(np.round(np.log2(max(radius, 1e-4) * 1.1 / TARGET_EDGE_M)), 1, 4))
    return np.asarray(trimesh.creation.icosphere(subdivisions=subdivisions).vertices) * radius


def _circle_points(radius: float, segments: int) -> np.ndarray:
    angles = np.arange(segments) * (2 * np.pi / segments)
    return np.stack([np.cos(angles) * radius, np.sin(angles) * radius, np.zeros(segments)], axis=1)


def _frame_from_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _placed(local: np.ndarray, rotation, centre) -> np.ndarray:
    """Points given in a solid's own frame, rotated by ``rotation`` (identity when None) and moved to ``centre``."""
    rot = np.eye(3) if rotation is None else np.asarray(rotation)
    return local @ rot.T + np.asarray(centre)


def rotation_xyz(roll_rad: float = 0.0, pitch_rad: float = 0.0, yaw_rad: float = 0.0) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class Ellipsoid(Solid):
    """An ellipsoid with semi-axes ``radii`` (m) along the columns of ``rotation``."""

    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radii: tuple[float, float, float] = (0.01, 0.01, 0.01)
    rotation: tuple[tuple[float, ...], ...] | None = None

    def points(self) -> np.ndarray:
        unit = _sphere_points(max(self.radii)) / max(self.radii)
        return _placed(unit * np.asarray(self.radii), self.rotation, self.centre)


@dataclass(frozen=True)
class Segment(Solid):
    """A solid along the segment from ``start`` to ``end`` (m)."""

    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    end: tuple[float, float, float] = (0.0, 0.0, 0.01)


@dataclass(frozen=True)
class RoundCone(Segment):
    """The hull of two spheres: a capsule when the radii agree, a horn when one is small (m)."""

    start_radius: float = 0.01
    end_radius: float = 0.01

    def points(self) -> np.ndarray:
        return np.concatenate(
            [_sphere_points(self.start_radius) + np.asarray(self.start), _sphere_points(self.end_radius) + np.asarray(self.end)]
        )


def chain(label: str, waypoints, radii, split: LabelSplit | None = None) -> list[RoundCone]:
    """Round cones through consecutive waypoints (m) with radii at each waypoint: tails, arms, claws."""
    pts = [tuple(float(c) for c in p) for p in waypoints]
    return [
        RoundCone(label, split, start=pts[i], end=pts[i + 1], start_radius=float(radii[i]), end_radius=float(radii[i + 1]))
        for i in range(len(pts) - 1)
    ]


@dataclass(frozen=True)
class RoundBox(Solid):
    """A box of full ``extents`` (m) whose edges are rounded with ``rounding`` (m)."""

    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extents: tuple[float, float, float] = (0.01, 0.01, 0.01)
    rounding: float = 0.0
    rotation: tuple[tuple[float, ...], ...] | None = None

    def points(self) -> np.ndarray:
        half = np.asarray(self.extents) / 2 - self.rounding
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        if self.rounding > 0:
            local = np.concatenate([_sphere_points(self.rounding) + c for c in corners])
        else:
            local = corners
        return _placed(local, self.rotation, self.centre)


@dataclass(frozen=True)
class Cylinder(Segment):
    """A flat-ended cylinder from ``start`` to ``end`` (m); ``segments`` sides (fewer sides roll less)."""

    radius: float = 0.01
    segments: int = 32

    def points(self) -> np.ndarray:
        a, b = np.asarray(self.start, float), np.asarray(self.end, float)
        rot = _frame_from_axis(b - a)
        ring = _circle_points(self.radius, self.segments) @ rot.T
        return np.concatenate([ring + a, ring + b])
