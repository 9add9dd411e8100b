"""Pixel features onto the scene cloud: each point in its own view, or averaged over every view that sees it.

:func:`scene_features` is the one entry point from an observation: it runs a
backbone over the views and returns a :class:`SceneFeatures`, which is what
every field is built from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naf_bench.features.backbones import Backbone, FeatureMap
from naf_bench.features.config import FeatureConfig
from naf_bench.sensing.cameras import RGBDView
from naf_bench.sensing.pointcloud import PointCloud


@dataclass(frozen=True)
class SceneFeatures:
    """A scene's cloud with per-point features (world frame, m)."""

    points: np.ndarray
    """(N, 3) float32 world coordinates (m)."""
    view_features: np.ndarray
    """(N, C) float32: each point's feature read in the view it was seen by (SparseDFF keeps views apart)."""
    fused_features: np.ndarray
    """(N, C) float32: each point's feature averaged over every view that sees it (DFF, OpenScene-style)."""
    view_ids: np.ndarray
    """(N,) int16 camera each point came from."""
    object_ids: np.ndarray
    """(N,) int32 object ids (for pictures and evaluation; no field reads them)."""
    part_ids: np.ndarray
    """(N,) int16 part ids (for pictures and evaluation; no field reads them)."""

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @property
    def dim(self) -> int:
        return int(self.fused_features.shape[1])

    def select(self, index: np.ndarray) -> "SceneFeatures":
        """The sub-scene of a boolean mask or an index array."""
        return SceneFeatures(self.points[index], self.view_features[index], self.fused_features[index],
                             self.view_ids[index], self.object_ids[index], self.part_ids[index])


def own_view_features(cloud: PointCloud, maps: list[FeatureMap]) -> np.ndarray:
    """(N, C) feature of each point at its pixel in the view it came from."""
    out = np.zeros((len(cloud), maps[0].dim), dtype=np.float32)
    for v, fmap in enumerate(maps):
        sel = cloud.view_ids == v
        if sel.any():
            out[sel] = fmap.sample(cloud.pixels[sel, 0], cloud.pixels[sel, 1])
    return out


def visibility(points: np.ndarray, view: RGBDView, tolerance_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which points a view sees, and where: (visible (N,), rows (N,), cols (N,)) with sub-pixel positions.

    A point is visible when it projects inside the image in front of the
    camera and the view's depth at the nearest pixel matches its own depth
    within ``tolerance_m`` (so occluded points are not).
    """
    cam = view.camera
    uv, z = cam.project(points.astype(np.float64))
    H, W = view.depth.shape
    cols, rows = uv[:, 0], uv[:, 1]
    r = np.rint(rows).astype(np.int64)
    c = np.rint(cols).astype(np.int64)
    inside = (z > 0) & (r >= 0) & (r < H) & (c >= 0) & (c < W)
    seen = np.zeros(len(points), dtype=bool)
    d = view.depth[r[inside], c[inside]]
    seen[inside] = (d > 0) & (np.abs(d - z[inside]) < tolerance_m)
    return seen, rows, cols


def multiview_features(cloud: PointCloud, views: list[RGBDView], maps: list[FeatureMap], tolerance_m: float) -> np.ndarray:
    """(N, C) feature of each point averaged over every view that sees it (its own view always counts)."""
    total = np.zeros((len(cloud), maps[0].dim), dtype=np.float64)
    count = np.zeros(len(cloud))
    for v, (view, fmap) in enumerate(zip(views, maps)):
        seen, rows, cols = visibility(cloud.points, view, tolerance_m)
        own = cloud.view_ids == v
        seen &= ~own
        if seen.any():
            total[seen] += fmap.sample(rows[seen], cols[seen])
            count[seen] += 1
        if own.any():  # the pixel the point came from, exactly
            total[own] += fmap.sample(cloud.pixels[own, 0], cloud.pixels[own, 1])
            count[own] += 1
    return (total / count[:, None]).astype(np.float32)


def normalise_rows(features: np.ndarray) -> np.ndarray:
    """Each row scaled to unit L2 norm (zero rows stay zero)."""
    norm = np.linalg.norm(features, axis=1, keepdims=True)
    return (features / np.maximum(norm, 1e-12)).astype(np.float32)


def scene_features(cloud: PointCloud, views: list[RGBDView], backbone: Backbone, cfg: FeatureConfig,
                   rng: np.random.Generator) -> SceneFeatures:
    """Run ``backbone`` over the views and carry its features onto ``cloud``'s points.

    ``cloud`` must come from ``views`` (its view ids and pixels index them),
    as :func:`naf_bench.sensing.observe.observe` returns them.
    """
    if len(cloud) == 0:
        raise ValueError("the scene cloud is empty: nothing to compute features for")
    maps = backbone.extract(views, rng)
    own = own_view_features(cloud, maps)
    fused = multiview_features(cloud, views, maps, cfg.visibility_tolerance_m)
    if cfg.normalise:
        own, fused = normalise_rows(own), normalise_rows(fused)
    return SceneFeatures(cloud.points.astype(np.float32), own, fused, cloud.view_ids.astype(np.int16),
                         cloud.object_ids.astype(np.int32), cloud.part_ids.astype(np.int16))


def feature_rng(scene_seed: int) -> np.random.Generator:
    """The generator for a scene's backbone noise: a fourth stream of the scene seed, independent of the three
    :func:`naf_bench.sensing.observe.observe` draws from it."""
    return np.random.default_rng(np.random.SeedSequence(scene_seed).spawn(4)[3])


def observation_features(obs, backbone: Backbone, cfg: FeatureConfig, rng: np.random.Generator) -> SceneFeatures:
    """:func:`scene_features` of a :class:`naf_bench.sensing.observe.Observation` (its object cloud and views)."""
    return scene_features(obs.cloud, obs.views, backbone, cfg, rng)
