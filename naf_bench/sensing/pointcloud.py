"""World-frame point clouds from RGBD views: back-projection, fusion, crop, table removal, downsampling.

Every point keeps where it came from (view id and pixel) and what it sees
(colour, object id, part id), so later stages can gather per-pixel features
and score grasps by part.

Why the filters are ours and not Open3D's (its wheel is hundreds of MB with a
web-app stack among its requirements, for four short functions):
``voxel_downsample`` keeps one real point a voxel, so its object and part ids
stay exact, where Open3D's voxel filter averages points and their attributes;
``fit_plane_ransac`` draws its hypotheses from the numpy Generator it is given,
where Open3D's plane segmentation draws from a process-wide generator (seeded
by a global call), against the project's rule of injected randomness; the
isolated-point filter is scipy's KD-tree radius count, as Open3D's is. PLY goes
through trimesh, already a dependency.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from naf_bench.config import CloudConfig
from naf_bench.sensing.cameras import RGBDView

PLY_ATTRIBUTES = (("view", "view_ids", np.int16), ("object", "object_ids", np.int32), ("part", "part_ids", np.int16))
"""The extra vertex properties of the PLY files naf-bench writes: (PLY name, :class:`PointCloud` field, type)."""


@dataclass(frozen=True)
class PointCloud:
    """N points in the world frame (m) with per-point attributes."""

    points: np.ndarray
    """(N, 3) float32 world coordinates (m)."""
    colors: np.ndarray
    """(N, 3) uint8 RGB."""
    view_ids: np.ndarray
    """(N,) int16 index of the camera the point was seen by."""
    pixels: np.ndarray
    """(N, 2) int32 (row, column) of the point in its view."""
    object_ids: np.ndarray
    """(N,) int32 object id (0 table, i >= 1 scene object i, -1 other)."""
    part_ids: np.ndarray
    """(N,) int16 part id in the shared vocabulary."""

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def select(self, mask_or_index: np.ndarray) -> "PointCloud":
        """The sub-cloud of a boolean mask or an index array."""
        return PointCloud(**{f.name: getattr(self, f.name)[mask_or_index] for f in fields(self)})

    @staticmethod
    def concatenate(clouds: list["PointCloud"]) -> "PointCloud":
        return PointCloud(**{f.name: np.concatenate([getattr(c, f.name) for c in clouds]) for f in fields(PointCloud)})


def back_project_view(view: RGBDView, view_id: int, keep=None) -> PointCloud:
    """All valid pixels of one view as a world-frame cloud; ``keep(points, object_ids)`` (a mask), when given,
    selects some of them before the other attributes are gathered (most of a view is table and floor)."""
    rows, cols = np.nonzero(view.depth > 0)
    depth = view.depth[rows, cols].astype(np.float64)
    uv = np.stack([cols, rows], axis=1).astype(np.float64)
    points = view.camera.back_project(uv, depth).astype(np.float32)
    object_ids = view.object_id[rows, cols].astype(np.int32)
    if keep is not None:
        k = np.flatnonzero(keep(points, object_ids))
        rows, cols, points, object_ids = rows[k], cols[k], points[k], object_ids[k]
    return PointCloud(
        points=points,
        colors=view.rgb[rows, cols].astype(np.uint8),
        view_ids=np.full(rows.shape, view_id, dtype=np.int16),
        pixels=np.stack([rows, cols], axis=1).astype(np.int32),
        object_ids=object_ids,
        part_ids=view.part_id[rows, cols].astype(np.int16),
    )


def fuse_views(views: list[RGBDView], keep=None) -> PointCloud:
    """Back-project every view and concatenate them, keeping each point's view id; ``keep``: see
    :func:`back_project_view` (the same points in the same order as selecting from the whole fused cloud)."""
    return PointCloud.concatenate([back_project_view(v, i, keep) for i, v in enumerate(views)])


def _in_workspace(points: np.ndarray, cfg: CloudConfig) -> np.ndarray:
    h = cfg.workspace_half_extent_m
    p = points
    return (np.abs(p[:, 0]) <= h) & (np.abs(p[:, 1]) <= h) & (p[:, 2] >= cfg.workspace_z_min_m) & (p[:, 2] <= cfg.workspace_z_max_m)


def crop_workspace(cloud: PointCloud, cfg: CloudConfig) -> PointCloud:
    """Keep the points inside the workspace box above the table (the paper's physical constraints)."""
    return cloud.select(_in_workspace(cloud.points, cfg))


def fit_plane_ransac(points: np.ndarray, threshold_m: float, iterations: int, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """RANSAC plane n . x + d = 0 (unit n, pointing up) with the most inliers, refined by least squares."""
    if len(points) < 3:
        raise ValueError("RANSAC needs at least 3 points")
    pts = points.astype(np.float64)
    sample_pool = pts if len(pts) <= 20000 else pts[rng.choice(len(pts), 20000, replace=False)]
    best_count, best = -1, None
    for _ in range(iterations):
        a, b, c = sample_pool[rng.choice(len(sample_pool), 3, replace=False)]
        n = np.cross(b - a, c - a)
        norm = np.linalg.norm(n)
        if norm < 1e-9:
            continue
        n /= norm
        d = -n @ a
        count = int(np.count_nonzero(np.abs(sample_pool @ n + d) < threshold_m))
        if count > best_count:
            best_count, best = count, (n, d)
    if best is None:
        raise ValueError("RANSAC found no plane (degenerate points)")
    n, d = best
    inliers = pts[np.abs(pts @ n + d) < threshold_m]
    centroid = inliers.mean(axis=0)
    _, _, vt = np.linalg.svd(inliers - centroid, full_matrices=False)
    n = vt[-1]
    if n[2] < 0:
        n = -n
    return n, float(-n @ centroid)


def remove_table_plane(cloud: PointCloud, cfg: CloudConfig, rng: np.random.Generator) -> PointCloud:
    """Drop the dominant plane (the table top) and everything below it."""
    n, d = fit_plane_ransac(cloud.points, cfg.ransac_threshold_m, cfg.ransac_iterations, rng)
    signed = cloud.points.astype(np.float64) @ n + d
    return cloud.select(signed >= cfg.ransac_threshold_m)


def voxel_downsample(cloud: PointCloud, voxel_m: float) -> PointCloud:
    """Keep one point a voxel: the one closest to the voxel's centroid (attributes stay consistent)."""
    if voxel_m <= 0 or len(cloud) == 0:
        return cloud
    keys = np.floor(cloud.points / voxel_m).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((counts.shape[0], 3))
    np.add.at(sums, inverse, cloud.points)
    centroids = sums / counts[:, None]
    dist = np.linalg.norm(cloud.points - centroids[inverse], axis=1)
    order = np.lexsort((dist, inverse))  # by voxel, then by distance to its centroid
    first = np.ones(len(order), dtype=bool)
    first[1:] = inverse[order][1:] != inverse[order][:-1]
    return cloud.select(np.sort(order[first]))


def remove_isolated_points(cloud: PointCloud, radius_m: float, min_neighbours: int) -> PointCloud:
    """Drop points with fewer than ``min_neighbours`` other points within ``radius_m`` (flying pixels)."""
    if min_neighbours <= 0 or len(cloud) == 0:
        return cloud
    from scipy.spatial import cKDTree

    tree = cKDTree(cloud.points)
    counts = tree.query_ball_point(cloud.points, radius_m, return_length=True) - 1
    return cloud.select(counts >= min_neighbours)


def segment_scene(cloud: PointCloud, mode: str, cfg: CloudConfig, rng: np.random.Generator, target_object_id: int | None = None) -> PointCloud:
    """Cut the scene's objects from the fused cloud.

    ``"simulator"``: the renderer's segmentation keeps the target object only
    (stands in for SAM in single-object scenes). ``"ransac"``: workspace crop
    and RANSAC table-plane removal, as in the paper's multi-object scenes.
    """
    if mode == "simulator":
        if target_object_id is None:
            raise ValueError("simulator segmentation needs the target object id")
        return cloud.select(cloud.object_ids == target_object_id)
    if mode == "ransac":
        return remove_table_plane(crop_workspace(cloud, cfg), cfg, rng)
    raise ValueError(f"unknown segmentation mode {mode!r}; valid: simulator, ransac")


def segment_views(views: list[RGBDView], mode: str, cfg: CloudConfig, rng: np.random.Generator,
                  target_object_id: int | None = None) -> PointCloud:
    """``segment_scene(fuse_views(views), ...)``, the same cloud, computed without the whole fused cloud."""
    if mode == "simulator":
        if target_object_id is None:
            raise ValueError("simulator segmentation needs the target object id")
        return fuse_views(views, lambda points, object_ids: object_ids == target_object_id)
    if mode == "ransac":
        return remove_table_plane(fuse_views(views, lambda points, object_ids: _in_workspace(points, cfg)), cfg, rng)
    raise ValueError(f"unknown segmentation mode {mode!r}; valid: simulator, ransac")


def write_ply(path, cloud: PointCloud) -> None:
    """Binary little-endian PLY (trimesh's writer): position (float, m, world frame), colour (uchar, with an opaque
    alpha), and the per-point ``view`` (short), ``object`` (int) and ``part`` (short) ids as extra vertex properties
    (:data:`PLY_ATTRIBUTES`), which MeshLab, CloudCompare and Open3D read as scalar fields."""
    import trimesh

    points = np.asarray(cloud.points, dtype=np.float64).reshape(-1, 3)
    carrier = trimesh.Trimesh(vertices=points, faces=np.zeros((0, 3), dtype=np.int64), process=False)
    rgba = np.concatenate([cloud.colors.astype(np.uint8), np.full((len(points), 1), 255, np.uint8)], axis=1)
    carrier.visual = trimesh.visual.ColorVisuals(carrier, vertex_colors=rgba)
    for name, attr, dtype in PLY_ATTRIBUTES:
        carrier.vertex_attributes[name] = getattr(cloud, attr).astype(dtype)
    data = trimesh.exchange.ply.export_ply(carrier, encoding="binary", include_attributes=True)
    with open(path, "wb") as fh:
        fh.write(data)


def read_ply(path) -> PointCloud:
    """Read a PLY written by :func:`write_ply` (trimesh's reader; the id properties from its typed vertex table).
    Pixels are not stored: they come back as zeros."""
    import trimesh

    from naf_bench.errors import NafBenchError

    try:
        loaded = trimesh.load(str(path), file_type="ply", process=False)
        vertex = loaded.metadata["_ply_raw"]["vertex"]["data"]  # trimesh keeps the file's typed vertex records here
    except Exception as exc:  # noqa: BLE001  trimesh's parser raises whatever a malformed file trips (IndexError too)
        raise NafBenchError(f"{path}: not a PLY point cloud naf-bench can read ({exc})") from None
    missing = [name for name in ("x", "y", "z", "red", "green", "blue", *(n for n, _, _ in PLY_ATTRIBUTES))
               if name not in vertex.dtype.names]
    if missing:
        raise NafBenchError(f"{path}: PLY vertex properties {missing} missing; naf-bench writes "
                            f"x y z red green blue {' '.join(n for n, _, _ in PLY_ATTRIBUTES)}")
    n = len(vertex)
    return PointCloud(
        points=np.stack([vertex["x"], vertex["y"], vertex["z"]], axis=1).astype(np.float32),
        colors=np.stack([vertex["red"], vertex["green"], vertex["blue"]], axis=1).astype(np.uint8),
        view_ids=vertex["view"].astype(np.int16),
        pixels=np.zeros((n, 2), dtype=np.int32),
        object_ids=vertex["object"].astype(np.int32),
        part_ids=vertex["part"].astype(np.int16),
    )
