"""One scene observed: sample, settle, render the four cameras, fuse, segment, downsample."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.sim.cameras import Cameras, RGBDView
from naf_bench.sim.pointcloud import PointCloud, fuse_views, remove_isolated_points, segment_scene, voxel_downsample
from naf_bench.sim.tasks import Task
from naf_bench.sim.world import World, build_world


@dataclass
class Observation:
    """What the sensors saw of one settled scene."""

    world: World
    views: list[RGBDView]
    fused: PointCloud
    """All valid pixels of all four views, world frame, before cropping."""
    cloud: PointCloud
    """The segmented, downsampled, outlier-filtered object cloud the methods work on."""


def seed_streams(seed: int, n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from one integer seed."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


def observe(task: Task, seed: int, cfg: BenchConfig) -> Observation:
    """Sample the task's scene with ``seed``, let it settle and sense it."""
    scene_rng, noise_rng, ransac_rng = seed_streams(seed, 3)
    scene = task.sample_scene(scene_rng)
    world = build_world(scene, cfg.world, cfg.camera)
    world.settle(cfg.world.settle_time_s)
    with Cameras(world, cfg.camera) as cameras:
        views = cameras.render(cfg.noise, noise_rng)
    fused = fuse_views(views)
    target_id = scene.object_index(scene.target) if scene.target else None
    cloud = segment_scene(fused, scene.segmentation, cfg.cloud, ransac_rng, target_id)
    cloud = voxel_downsample(cloud, cfg.cloud.voxel_size_m)
    cloud = remove_isolated_points(cloud, cfg.cloud.outlier_radius_m, cfg.cloud.outlier_min_neighbours)
    return Observation(world, views, fused, cloud)
