"""One settled scene observed: render the four cameras, fuse, segment, downsample.

The scene comes from :func:`naf_bench.scene.tasks.scene_for` already at rest;
the cameras see it exactly as the lift test starts from it (nothing is stepped
here).
"""

from __future__ import annotations

from dataclasses import dataclass

from naf_bench.config import BenchConfig
from naf_bench.scene.tasks import SCENE_STREAM, Task, scene_for, seed_streams
from naf_bench.scene.world import Scene, World, build_world
from naf_bench.sensing.cameras import Cameras, RGBDView
from naf_bench.sensing.pointcloud import (
    PointCloud,
    fuse_views,
    remove_isolated_points,
    segment_scene,
    voxel_downsample,
)


@dataclass
class Observation:
    """What the sensors saw of one settled scene."""

    world: World
    views: list[RGBDView]
    fused: PointCloud
    """All valid pixels of all four views, world frame, before cropping."""
    cloud: PointCloud
    """The segmented, downsampled, outlier-filtered object cloud the methods work on."""


def observe_scene(scene: Scene, seed: int, cfg: BenchConfig) -> Observation:
    """Sense a settled ``scene``; ``seed`` draws the depth noise and the RANSAC hypotheses."""
    streams = seed_streams(seed, 3)
    noise_rng, ransac_rng = (s for i, s in enumerate(streams) if i != SCENE_STREAM)
    world = build_world(scene, cfg.world, cfg.camera)
    with Cameras(world, cfg.camera) as cameras:
        views = cameras.render(cfg.noise, noise_rng)
    fused = fuse_views(views)
    target_id = scene.object_index(scene.target) if scene.target else None
    cloud = segment_scene(fused, scene.segmentation, cfg.cloud, ransac_rng, target_id)
    cloud = voxel_downsample(cloud, cfg.cloud.voxel_size_m)
    cloud = remove_isolated_points(cloud, cfg.cloud.outlier_radius_m, cfg.cloud.outlier_min_neighbours)
    return Observation(world, views, fused, cloud)


def observe(task: Task | str, seed: int, cfg: BenchConfig) -> Observation:
    """Sample the task's settled scene with ``seed`` (under ``cfg.world``'s physics) and sense it."""
    return observe_scene(scene_for(task, seed, cfg.world), seed, cfg)
