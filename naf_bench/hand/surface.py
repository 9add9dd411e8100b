"""Points fixed to the hand's links: surface query points (for features) and keypoints (for E_spen).

Query points (paper section 3.3, SparseDFF's rule): sampled once in the
canonical pose on the visual surface of the palm and finger links. Each link
gets a share of the points proportional to its surface area times a density
weight (distal links x4, middle phalanges x3.2, the rest x1); within a link,
dense area-uniform candidates are thinned by farthest-point sampling so the
points cover the surface evenly. The sampler only uses the Generator it is
given.

Keypoints: points on the axes of the collision capsules and on the mid-planes
of the collision boxes, about ``keypoint_spacing_m`` apart (the palm's
forearm and wrist are left out).
"""

from __future__ import annotations

import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.hand.config import HandConfig
from naf_bench.hand.constants import DISTAL_LINKS, MIDDLE_LINKS
from naf_bench.hand.geometry import HandGeometry


def link_weights(geometry: HandGeometry, cfg: HandConfig) -> np.ndarray:
    """Sampling density factor of each link (order ``geometry.link_names``)."""
    weights = np.ones(len(geometry.link_names))
    for k, name in enumerate(geometry.link_names):
        if name in DISTAL_LINKS:
            weights[k] = cfg.distal_weight
        elif name in MIDDLE_LINKS:
            weights[k] = cfg.middle_weight
    return weights


def _triangle_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def _allocate(shares: np.ndarray, total: int) -> np.ndarray:
    """Integer counts summing to ``total`` proportional to ``shares`` (largest remainder; ties by index)."""
    exact = shares / shares.sum() * total
    counts = np.floor(exact).astype(np.int64)
    order = np.lexsort((np.arange(len(shares)), -(exact - counts)))
    counts[order[: total - counts.sum()]] += 1
    return counts


def farthest_point_indices(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` points chosen by farthest-point sampling from a random first point."""
    if n >= len(points):
        return np.arange(len(points))
    chosen = np.empty(n, dtype=np.int64)
    chosen[0] = int(rng.integers(len(points)))
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for k in range(1, n):
        chosen[k] = int(np.argmax(dist))
        dist = np.minimum(dist, np.linalg.norm(points - points[chosen[k]], axis=1))
    return chosen


def sample_query_points(geometry: HandGeometry, cfg: HandConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``cfg.n_query_points`` points in link frames (Q, 3), and the link index of each (Q,)."""
    if cfg.n_query_points < 1:
        raise NafBenchError(f"hand.n_query_points must be at least 1, got {cfg.n_query_points}")
    if cfg.distal_weight <= 0 or cfg.middle_weight <= 0 or cfg.surface_oversample < 1:
        raise NafBenchError("hand.distal_weight and hand.middle_weight must be positive and hand.surface_oversample at least 1")
    weights = link_weights(geometry, cfg)
    areas = [_triangle_areas(m.vertices, m.faces) for m in geometry.meshes]
    shares = np.array([a.sum() * weights[m.link] for a, m in zip(areas, geometry.meshes)])
    counts = _allocate(shares, cfg.n_query_points)
    points, links = [], []
    for mesh, area, count in zip(geometry.meshes, areas, counts):
        if count == 0:
            continue
        n_dense = int(count * cfg.surface_oversample)
        faces = rng.choice(len(mesh.faces), size=n_dense, p=area / area.sum())
        u, v = rng.random(n_dense), rng.random(n_dense)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        tri = mesh.vertices[mesh.faces[faces]]
        dense = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
        keep = farthest_point_indices(dense, int(count), rng)
        points.append(dense[keep])
        links.append(np.full(len(keep), mesh.link, dtype=np.int64))
    return np.concatenate(points), np.concatenate(links)


def keypoints(geometry: HandGeometry, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Self-penetration keypoints in link frames (K, 3) and their link indices (K,)."""
    if spacing_m <= 0:
        raise NafBenchError(f"hand.keypoint_spacing_m must be positive, got {spacing_m}")
    p = geometry.primitives
    points, links = [], []
    for link, a, b in zip(p.capsule_link, p.capsule_a, p.capsule_b):
        if geometry.link_parent[link] < 0:
            continue  # wrist and forearm: rigid with the palm, far from the fingers
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing_m)) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        points.append(a + t * (b - a))
        links.append(np.full(n, link))
    for link, rot, centre, half in zip(p.box_link, p.box_rot, p.box_centre, p.box_half):
        # a grid over the box's mid-plane across its thinnest axis, inset by the half thickness
        thin = int(np.argmin(half))
        axes = [k for k in range(3) if k != thin]
        grids = []
        for k in axes:
            extent = max(half[k] - half[thin], 0.0)
            n = max(1, int(np.ceil(2 * extent / spacing_m)) + 1)
            grids.append(np.linspace(-extent, extent, n))
        g0, g1 = np.meshgrid(*grids, indexing="ij")
        local = np.zeros((g0.size, 3))
        local[:, axes[0]] = g0.ravel()
        local[:, axes[1]] = g1.ravel()
        points.append(local @ rot.T + centre)
        links.append(np.full(len(local), link))
    return np.concatenate(points), np.concatenate(links).astype(np.int64)


def spen_pair_mask(geometry: HandGeometry, keypoint_link: np.ndarray) -> np.ndarray:
    """(K, K) bool: pairs counted by E_spen, on different links that are not joined by a joint.

    Adjacency skips links without collision geometry (a knuckle, the thumb's
    base and hub), so e.g. a proximal phalanx and the palm count as adjacent:
    their keypoints meet at the joint by construction.
    """
    parent = np.asarray(geometry.collision_parent)
    a, b = keypoint_link[:, None], keypoint_link[None, :]
    adjacent = (parent[a] == b) | (parent[b] == a)
    return (a != b) & ~adjacent
