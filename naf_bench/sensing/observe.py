"""One settled scene observed: render the four cameras, fuse, segment, downsample.

The scene comes from :func:`naf_bench.scene.tasks.scene_for` already at rest;
the cameras see it exactly as the lift test starts from it (nothing is stepped
here). ``observe(..., cache=True)`` keeps the views and the cloud on disk
(:mod:`naf_bench.sensing.cache`), so a scene is sensed once per machine. Every
view carries the scene's labelled surfaces (:func:`part_surfaces`, ground truth
like the segmentation images); they are a function of the settled scene alone,
so they are computed again rather than cached.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.geometry import quat_to_mat
from naf_bench.scene.tasks import SCENE_STREAM, Task, scene_for, seed_streams
from naf_bench.scene.world import Scene, World, build_world
from naf_bench.sensing.cameras import Cameras, PartSurfaces, RGBDView, set_depth_range
from naf_bench.sensing.pointcloud import (
    PointCloud,
    fuse_views,
    remove_isolated_points,
    segment_views,
    voxel_downsample,
)


class Observation:
    """What the sensors saw of one settled scene.

    ``world`` (the compiled scene the cameras looked at) and ``fused`` are made on first use when the observation
    came from the cache; both are the same as a fresh sensing's."""

    def __init__(self, scene: Scene, views: list[RGBDView], cloud: PointCloud, cfg: BenchConfig, world: World | None = None,
                 fused: PointCloud | None = None, from_cache: bool = False):
        self.scene = scene
        self.views = views
        self.cloud = cloud
        """The segmented, downsampled, outlier-filtered object cloud the methods work on."""
        self.cfg = cfg
        self.from_cache = from_cache
        """True if the views and cloud were read from the observation cache."""
        self._world = world
        self._fused = fused

    @property
    def world(self) -> World:
        """The compiled, settled scene (depth range set for the cameras, as when it was rendered)."""
        if self._world is None:
            self._world = build_world(self.scene, self.cfg.world, self.cfg.camera)
            set_depth_range(self._world.model, self.cfg.camera)
        return self._world

    @property
    def fused(self) -> PointCloud:
        """All valid pixels of all four views, world frame, before cropping."""
        if self._fused is None:
            self._fused = fuse_views(self.views)
        return self._fused


def part_surfaces(scene: Scene) -> PartSurfaces:
    """The labelled visual surfaces of ``scene``'s objects at their (settled) poses, world frame: every part mesh's
    triangles (centroid, area) moved by its object's pose, with object id (1-based, as the segmentation) and part id.
    What the simulator knows of where each part lies, whatever the cameras see of it."""
    points, areas, objects, parts = [], [], [], []
    for i, placed in enumerate(scene.objects):
        rot = quat_to_mat(np.asarray(placed.quat, dtype=np.float64))
        pos = np.asarray(placed.pos, dtype=np.float64)
        for part in placed.model.parts:
            tri = np.asarray(part.vertices, dtype=np.float64)[np.asarray(part.faces)]  # (F, 3, 3) object frame
            if len(tri) == 0:
                continue
            area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            points.append(tri.mean(axis=1) @ rot.T + pos)
            areas.append(area)
            objects.append(np.full(len(tri), i + 1, dtype=np.int32))
            parts.append(np.full(len(tri), part.part_id, dtype=np.int16))
    if not points:
        return PartSurfaces(np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int32), np.zeros(0, np.int16))
    return PartSurfaces(np.concatenate(points), np.concatenate(areas), np.concatenate(objects), np.concatenate(parts))


def with_surfaces(views: list[RGBDView], scene: Scene) -> list[RGBDView]:
    """``views`` carrying ``scene``'s labelled surfaces (:func:`part_surfaces`, one object shared by all)."""
    surfaces = part_surfaces(scene)
    return [dataclasses.replace(view, surfaces=surfaces) for view in views]


def object_cloud(views: list[RGBDView], scene: Scene, ransac_rng, cfg: BenchConfig) -> PointCloud:
    """The object cloud cut from the fused ``views`` (``ransac_rng`` draws the RANSAC hypotheses): segmented
    (:func:`~naf_bench.sensing.pointcloud.segment_scene`), voxel-downsampled, isolated points removed."""
    target_id = scene.object_index(scene.target) if scene.target else None
    cloud = segment_views(views, scene.segmentation, cfg.cloud, ransac_rng, target_id)
    cloud = voxel_downsample(cloud, cfg.cloud.voxel_size_m)
    return remove_isolated_points(cloud, cfg.cloud.outlier_radius_m, cfg.cloud.outlier_min_neighbours)


def observe_scene(scene: Scene, seed: int, cfg: BenchConfig, cache: bool = False, task_name: str | None = None) -> Observation:
    """Sense a settled ``scene``; ``seed`` draws the depth noise and the RANSAC hypotheses.

    ``cache``: read the observation from the cache folder if it holds this one, else sense and write it there
    (:mod:`naf_bench.sensing.cache`; nothing is cached when ``fields.cache_dir`` is ""). ``task_name`` only names the
    file (default the scene's name)."""
    from naf_bench.sensing import cache as obs_cache

    folder = obs_cache.observation_cache_folder(cfg) if cache else None
    path = key = None
    if folder is not None:
        key = obs_cache.observation_key(scene, seed, cfg)
        path = obs_cache.cache_path(folder, task_name or scene.name, seed, key)
        stored = obs_cache.load_observation(path, key, cfg) if path.is_file() else None
        if stored is not None:
            return Observation(scene, with_surfaces(stored[0], scene), stored[1], cfg, from_cache=True)
    streams = seed_streams(seed, 3)
    noise_rng, ransac_rng = (s for i, s in enumerate(streams) if i != SCENE_STREAM)
    world = build_world(scene, cfg.world, cfg.camera)
    with Cameras(world, cfg.camera) as cameras:
        views = with_surfaces(cameras.render(cfg.noise, noise_rng), scene)
    cloud = object_cloud(views, scene, ransac_rng, cfg)
    if path is not None:
        obs_cache.save_observation(path, key, views, cloud)
    return Observation(scene, views, cloud, cfg, world=world)


def observe(task: Task | str, seed: int, cfg: BenchConfig, cache: bool = False) -> Observation:
    """Sample the task's settled scene with ``seed`` (under ``cfg.world``'s physics) and sense it (``cache``: see
    :func:`observe_scene`)."""
    scene = scene_for(task, seed, cfg.world)
    name = task if isinstance(task, str) else task.name
    return observe_scene(scene, seed, cfg, cache=cache, task_name=name)
