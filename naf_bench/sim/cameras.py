"""Four RGBD cameras at the table corners, and offscreen rendering of aligned RGB, depth and segmentation.

Conventions (checked by tests/test_cameras.py):

- Intrinsics ``K`` follow OpenCV: pixel (u, v) = (column, row), the centre of
  the top-left pixel is (0, 0), ``u = fx * x / z + cx`` with camera +x right,
  +y down, +z forward (the viewing direction).
- Extrinsics ``T_world_cam`` (4x4) map OpenCV camera coordinates to the world
  frame (z up, origin at the table-top centre), in metres.
- MuJoCo's own camera frame looks along -z with +y up; it is the OpenCV frame
  rotated by pi about x. Quaternions are w, x, y, z.
- Depth is z-depth along the optical axis in metres (not range); 0 marks an
  invalid pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from naf_bench.config import CameraConfig, DepthNoiseConfig
from naf_bench.sim.geometry import mat_to_quat

OPENCV_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])
"""Rotation taking MuJoCo camera axes to OpenCV camera axes (and back: it is its own inverse)."""


@dataclass(frozen=True)
class CameraPose:
    """One camera's pose and pinhole intrinsics."""

    name: str
    position: np.ndarray
    """Optical centre in the world frame (m)."""
    rotation: np.ndarray
    """3x3 rotation, OpenCV camera axes expressed in the world frame (columns x, y, z)."""
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @property
    def K(self) -> np.ndarray:
        """3x3 OpenCV intrinsic matrix (pixels)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def T_world_cam(self) -> np.ndarray:
        """4x4 transform from OpenCV camera coordinates to world coordinates (m)."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        T[:3, 3] = self.position
        return T

    @property
    def mujoco_quat(self) -> np.ndarray:
        """Orientation of MuJoCo's camera frame in the world (w, x, y, z)."""
        return mat_to_quat(self.rotation @ OPENCV_FROM_MUJOCO)

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and z-depths (N,) of world points."""
        cam = (points_world - self.position) @ self.rotation
        z = cam[:, 2]
        uv = np.stack([self.fx * cam[:, 0] / z + self.cx, self.fy * cam[:, 1] / z + self.cy], axis=1)
        return uv, z

    def back_project(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points (N, 3) of pixel coordinates (N, 2) at z-depths (N,) (m)."""
        x = (uv[:, 0] - self.cx) / self.fx * depth
        y = (uv[:, 1] - self.cy) / self.fy * depth
        cam = np.stack([x, y, depth], axis=1)
        return cam @ self.rotation.T + self.position


def look_at_rotation(position: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV camera rotation (columns x right, y down, z forward) looking from ``position`` at ``target``."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, float))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return np.stack([right, down, forward], axis=1)


def camera_layout(cfg: CameraConfig) -> list[CameraPose]:
    """The four corner cameras, ``cfg.height_m`` above the table, aimed at its centre."""
    fx = (cfg.width_px / 2) / math.tan(math.radians(cfg.hfov_deg) / 2)
    fy = (cfg.height_px / 2) / math.tan(math.radians(cfg.vfov_deg) / 2)
    cx = (cfg.width_px - 1) / 2
    cy = (cfg.height_px - 1) / 2
    poses = []
    o = cfg.corner_offset_m
    for i, (sx, sy) in enumerate([(1, 1), (-1, 1), (-1, -1), (1, -1)]):
        pos = np.array([sx * o, sy * o, cfg.height_m])
        rot = look_at_rotation(pos, np.zeros(3))
        poses.append(CameraPose(f"cam{i}", pos, rot, fx, fy, cx, cy, cfg.width_px, cfg.height_px))
    return poses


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
            object_id = np.where(geom >= 0, self.world.geom_object_id[np.clip(geom, 0, None)], -1).astype(np.int32)
            part = np.where(geom >= 0, self.world.geom_part_id[np.clip(geom, 0, None)], 0).astype(np.int16)
            depth = apply_depth_noise(depth, noise, rng)
            views.append(RGBDView(pose, rgb, depth, object_id, part))
        del model
        return views
