"""Offscreen rendering of the corner cameras' aligned RGB, depth and segmentation, and the depth-noise model.

Camera poses and intrinsics come from :mod:`naf_bench.scene.camera_rig` (OpenCV
conventions, documented there). Depth is z-depth along the optical axis in
metres (not range); 0 marks an invalid pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from naf_bench.config import CameraConfig, DepthNoiseConfig
from naf_bench.scene.camera_rig import CameraPose, camera_layout
from naf_bench.scene.world import BACKGROUND_OBJECT_ID


@dataclass(frozen=True)
class RGBDView:
    """One camera's aligned images.

    ``rgb`` (H, W, 3) uint8; ``depth`` (H, W) float32 z-depth in m, 0 invalid;
    ``object_id`` (H, W) int32 (-1 background or robot, 0 table, i >= 1 scene
    object i); ``part_id`` (H, W) int16 (index into the part vocabulary).
    """

    camera: CameraPose
    rgb: np.ndarray
    depth: np.ndarray
    object_id: np.ndarray
    part_id: np.ndarray


def apply_depth_noise(depth: np.ndarray, cfg: DepthNoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """Time-of-flight style noise: axial Gaussian growing with depth, dropouts at depth edges, quantisation.

    The axial standard deviation is ``sigma_base + sigma_quadratic * (z - 0.4)^2``
    (after Nguyen et al., 2012). Pixels next to a depth jump larger than
    ``edge_jump_m`` become invalid (0), as flying pixels are filtered on real sensors.
    """
    if not cfg.enabled:
        return depth
    valid = depth > 0
    out = depth.astype(np.float64)
    sigma = cfg.sigma_base_m + cfg.sigma_quadratic * (out - 0.4) ** 2
    out = out + rng.standard_normal(out.shape) * sigma
    jump = np.zeros(depth.shape, dtype=bool)
    dy = np.abs(np.diff(depth, axis=0)) > cfg.edge_jump_m
    dx = np.abs(np.diff(depth, axis=1)) > cfg.edge_jump_m
    jump[1:, :] |= dy
    jump[:-1, :] |= dy
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    if cfg.quantisation_m > 0:
        out = np.round(out / cfg.quantisation_m) * cfg.quantisation_m
    out[~valid | jump] = 0.0
    return out.astype(np.float32)


class Cameras:
    """Offscreen renderer for the four corner cameras of a compiled world (MUJOCO_GL=egl)."""

    def __init__(self, world, cfg: CameraConfig):
        self.world = world
        self.cfg = cfg
        self.poses = camera_layout(cfg)
        self._renderer = mujoco.Renderer(world.model, cfg.height_px, cfg.width_px)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for group in (0, 1, 2):  # table, object visuals; not the collision pieces (group 3)
            self._option.geomgroup[group] = 1
        # Near and far planes in units of the model extent; depth precision depends on them.
        world.model.vis.map.znear = cfg.near_m / world.model.stat.extent
        world.model.vis.map.zfar = (cfg.max_depth_m + 1.0) / world.model.stat.extent

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render(self, noise: DepthNoiseConfig, rng: np.random.Generator) -> list[RGBDView]:
        """Render every camera; ``rng`` drives the depth noise (one stream, cameras in order)."""
        views = []
        r = self._renderer
        model, data = self.world.model, self.world.data
        for pose in self.poses:
            r.update_scene(data, camera=pose.name, scene_option=self._option)
            rgb = r.render().copy()
            r.enable_depth_rendering()
            r.update_scene(data, camera=pose.name, scene_option=self._option)
            depth = r.render().astype(np.float32)
            r.disable_depth_rendering()
            r.enable_segmentation_rendering()
            r.update_scene(data, camera=pose.name, scene_option=self._option)
            seg = r.render()
            r.disable_segmentation_rendering()
            depth[(depth >= self.cfg.max_depth_m) | (depth <= self.cfg.near_m)] = 0.0
            geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
            object_id = np.where(geom >= 0, self.world.geom_object_id[np.clip(geom, 0, None)], BACKGROUND_OBJECT_ID).astype(np.int32)
            part = np.where(geom >= 0, self.world.geom_part_id[np.clip(geom, 0, None)], 0).astype(np.int16)
            depth = apply_depth_noise(depth, noise, rng)
            views.append(RGBDView(pose, rgb, depth, object_id, part))
        del model
        return views
