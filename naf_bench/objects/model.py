"""The object model every generator produces and the world consumes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naf_bench.objects.parts import part_id


@dataclass(frozen=True)
class PartMesh:
    """One semantically labelled piece of an object's visual surface.

    Vertices are in the object frame (m); faces index them counter-clockwise
    seen from outside.
    """

    label: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float]

    @property
    def part_id(self) -> int:
        return part_id(self.label)


@dataclass(frozen=True)
class ObjectModel:
    """A rigid object: labelled visual parts, convex collision pieces, mass.

    ``collision`` holds the vertex arrays of convex pieces in the object frame
    (m); the simulator takes their convex hulls. The object frame has z up and
    its origin where the generator puts it; :attr:`min_z` tells how far the
    lowest point lies below it.
    """

    name: str
    category: str
    parts: tuple[PartMesh, ...]
    collision: tuple[np.ndarray, ...]
    mass_kg: float

    @property
    def vertices(self) -> np.ndarray:
        return np.concatenate([p.vertices for p in self.parts])

    @property
    def min_z(self) -> float:
        return float(self.vertices[:, 2].min())

    @property
    def part_labels(self) -> tuple[str, ...]:
        seen: list[str] = []
        for p in self.parts:
            if p.label not in seen:
                seen.append(p.label)
        return tuple(seen)
