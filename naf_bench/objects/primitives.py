"""Simple single-part solids: the box, sphere and cylinder of the ``primitives`` task."""

from __future__ import annotations

import numpy as np
import trimesh

from naf_bench.objects.model import ObjectModel, PartMesh


def _solid(name: str, category: str, mesh: trimesh.Trimesh, rgba, density_kg_m3: float) -> ObjectModel:
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int32)
    return ObjectModel(
        name=name,
        category=category,
        parts=(PartMesh("body", verts, faces, tuple(rgba)),),
        collision=(verts,),
        mass_kg=float(mesh.volume * density_kg_m3),
    )


def box(name: str, extents_m, rgba=(0.8, 0.3, 0.2, 1.0), density_kg_m3: float = 400.0) -> ObjectModel:
    """An axis-aligned box with the given full extents (m), centred on its origin."""
    return _solid(name, "box", trimesh.creation.box(extents=extents_m), rgba, density_kg_m3)


def sphere(name: str, radius_m: float, rgba=(0.2, 0.6, 0.9, 1.0), density_kg_m3: float = 300.0) -> ObjectModel:
    """A sphere of the given radius (m), centred on its origin."""
    return _solid(name, "sphere", trimesh.creation.icosphere(subdivisions=4, radius=radius_m), rgba, density_kg_m3)


def cylinder(name: str, radius_m: float, height_m: float, rgba=(0.3, 0.8, 0.3, 1.0), density_kg_m3: float = 400.0) -> ObjectModel:
    """An upright cylinder (axis z) of the given radius and height (m), centred on its origin."""
    return _solid(name, "cylinder", trimesh.creation.cylinder(radius=radius_m, height=height_m, sections=48), rgba, density_kg_m3)
