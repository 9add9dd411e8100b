"""From a blueprint of labelled convex solids to an :class:`ObjectModel`.

1. Each solid becomes a manifold3d hull with its own *original id*; the solids
   are united (and cut-outs subtracted) by manifold3d into one watertight mesh.
2. Every face of the result inherits the label of the solid it came from
   (manifold3d keeps each triangle's original id through booleans, so the
   label is exact, not a nearest-surface guess); :class:`LabelSplit` rules then
   relabel faces by their normal (top of the trunk -> "back").
3. The object frame is re-centred: x, y at the centre of the bounding box,
   z = 0 at the lowest point, so the object stands on z = 0.
4. CoACD cuts the mesh into at most :attr:`CollisionConfig.max_pieces` convex
   pieces for MuJoCo; their coverage of the mesh volume is measured.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d
import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from naf_bench.objects.model import ObjectModel, PartMesh
from naf_bench.objects.parts import part_id
from naf_bench.objects.shapes import Solid

RGBA = tuple[float, float, float, float]
SIMPLIFY_TOLERANCE_M = 0.0007
"""Largest surface deviation the union's simplification may introduce (m); keeps a toy at a few thousand faces."""


@dataclass(frozen=True)
class Blueprint:
    """What a generator returns: labelled solids, colours and mass of one object instance."""

    category: str
    solids: tuple[Solid, ...]
    mass_kg: float
    colours: dict[str, RGBA]
    """Paint of each part label (the toy's look in RGB renders)."""
    cutouts: tuple[Solid, ...] = ()
    """Solids subtracted after the union (the inside of a mug)."""
    params: dict[str, float] = field(default_factory=dict)
    """The shape parameters this instance was built with (recorded in the asset index)."""
    scale: float = 1.0
    """Uniform scale applied to every solid (the instance's overall size factor)."""


@dataclass(frozen=True)
class CollisionConfig:
    """CoACD settings for the convex collision pieces."""

    threshold: float = 0.04
    """CoACD concavity threshold (dimensionless, fraction of the bounding-box diagonal): lower, more pieces."""
    max_pieces: int = 20
    """Most convex pieces an object may have."""
    mcts_iterations: int = 60
    """CoACD search iterations per cut (its default 150 costs twice the time for no measured coverage gain)."""
    seed: int = 0
    """CoACD random seed (fixed, so assets regenerate identically)."""


@dataclass(frozen=True)
class BuiltObject:
    """An object and the quality numbers measured while building it."""

    model: ObjectModel
    vertices: np.ndarray
    """(V, 3) float64 vertices of the whole watertight surface, object frame (m)."""
    faces: np.ndarray
    """(F, 3) int32 faces, counter-clockwise seen from outside."""
    face_part_ids: np.ndarray
    """(F,) int16 part id (shared vocabulary) of every face."""
    stats: dict[str, float]


def _solid_manifold(solid: Solid, scale: float) -> manifold3d.Manifold:
    return manifold3d.Manifold.hull_points(np.asarray(solid.points(), dtype=np.float64) * scale).as_original()


def labelled_surface(blueprint: Blueprint) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """United surface of the blueprint: vertices (m), faces and each face's label (before re-centring)."""
    pieces, labels_of_id, splits_of_id = [], {}, {}
    for solid in blueprint.solids:
        piece = _solid_manifold(solid, blueprint.scale)
        labels_of_id[piece.original_id()] = solid.label
        splits_of_id[piece.original_id()] = solid.split
        pieces.append(piece)
    union = manifold3d.Manifold.batch_boolean(pieces, manifold3d.OpType.Add)
    if blueprint.cutouts:
        cuts = []
        for solid in blueprint.cutouts:
            piece = _solid_manifold(solid, blueprint.scale)
            labels_of_id[piece.original_id()] = solid.label
            splits_of_id[piece.original_id()] = solid.split
            cuts.append(piece)
        union = manifold3d.Manifold.batch_boolean([union, *cuts], manifold3d.OpType.Subtract)
    if union.status() != manifold3d.Error.NoError or union.is_empty():
        raise ValueError(f"{blueprint.category}: the union of its solids is invalid ({union.status()})")
    mesh = union.simplify(SIMPLIFY_TOLERANCE_M).to_mesh()  # keeps each triangle's original id
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3
    run_ids = np.asarray(mesh.run_original_id, dtype=np.int64)
    face_source = np.repeat(run_ids, np.diff(run_index))
    normals = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-15)
    labels = []
    for source, normal in zip(face_source, normals):
        split = splits_of_id[int(source)]
        if split is not None and float(normal @ np.asarray(split.axis)) >= split.min_cos:
            labels.append(split.label)
        else:
            labels.append(labels_of_id[int(source)])
    return vertices, faces, labels


def hull_coverage(vertices: np.ndarray, faces: np.ndarray, hulls: list[np.ndarray]) -> float:
    """Fraction of the mesh's volume inside the union of the convex pieces (exact, by manifold3d booleans)."""
    solid = manifold3d.Manifold(manifold3d.Mesh(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32)))
    union = manifold3d.Manifold.batch_boolean([manifold3d.Manifold.hull_points(np.asarray(h, np.float64)) for h in hulls],
                                              manifold3d.OpType.Add)
    return float((solid ^ union).volume() / solid.volume())  # ^ is the intersection


def convex_pieces(vertices: np.ndarray, faces: np.ndarray, cfg: CollisionConfig) -> list[np.ndarray]:
    """CoACD convex decomposition: each piece's hull vertices (float32-exact float64, m)."""
    import coacd

    coacd.set_log_level("error")
    result = coacd.run_coacd(
        coacd.Mesh(vertices, faces),
        threshold=cfg.threshold,
        max_convex_hull=cfg.max_pieces,
        preprocess_mode="off",  # the manifold3d union is already watertight and manifold
        mcts_iterations=cfg.mcts_iterations,
        seed=cfg.seed,
    )
    pieces = []
    for verts, _ in result:
        verts = np.asarray(verts, dtype=np.float64)
        verts = verts[ConvexHull(verts).vertices]
        pieces.append(verts.astype(np.float32).astype(np.float64))
    # a stable order (CoACD's is stable for a seed, but sorting makes the asset independent of it)
    pieces.sort(key=lambda v: tuple(np.round(v.mean(axis=0), 6)))
    return pieces


def build_object(blueprint: Blueprint, name: str, collision: CollisionConfig = CollisionConfig()) -> BuiltObject:
    """Build the labelled, watertight, re-centred object of ``blueprint`` with convex collision pieces."""
    vertices, faces, labels = labelled_surface(blueprint)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    vertices = vertices - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    vertices = vertices.astype(np.float32).astype(np.float64)  # what the asset stores
    surface = trimesh.Trimesh(vertices, faces, process=False)
    if not (surface.is_watertight and surface.is_winding_consistent and surface.volume > 0):
        raise ValueError(f"{name}: the united surface is not a closed, consistently wound solid")
    face_part_ids = np.array([part_id(lab) for lab in labels], dtype=np.int16)
    declared = {s.label for s in blueprint.solids} | {s.split.label for s in blueprint.solids if s.split}
    if declared - set(labels):
        raise ValueError(f"{name}: parts {sorted(declared - set(labels))} vanished inside other solids")
    hulls = convex_pieces(vertices, faces.astype(np.int32), collision)
    parts = []
    for pid in sorted(set(face_part_ids.tolist())):
        label = labels[int(np.flatnonzero(face_part_ids == pid)[0])]
        sel = faces[face_part_ids == pid]
        used, inverse = np.unique(sel.reshape(-1), return_inverse=True)
        parts.append(PartMesh(label, vertices[used], inverse.reshape(-1, 3).astype(np.int32), blueprint.colours[label]))
    hull_volume = float(sum(ConvexHull(h).volume for h in hulls))
    stats = {
        "faces": float(len(faces)),
        "volume_m3": float(surface.volume),
        "hull_pieces": float(len(hulls)),
        "hull_volume_ratio": hull_volume / float(surface.volume),
        "hull_coverage": hull_coverage(vertices, faces, hulls),
        "mass_kg": float(blueprint.mass_kg),
        "size_x_m": float(np.ptp(vertices[:, 0])),
        "size_y_m": float(np.ptp(vertices[:, 1])),
        "size_z_m": float(np.ptp(vertices[:, 2])),
    }
    model = ObjectModel(name=name, category=blueprint.category, parts=tuple(parts), collision=tuple(hulls), mass_kg=float(blueprint.mass_kg))
    return BuiltObject(model, vertices, faces.astype(np.int32), face_part_ids, stats)
