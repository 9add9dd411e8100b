"""Where the four RGBD cameras stand: poses and intrinsics of the corner rig (part of the world, rendered by sensing).

Conventions (checked by tests/test_cameras.py):

- Intrinsics ``K`` follow OpenCV: pixel (u, v) = (column, row), the centre of
  the top-left pixel is (0, 0), ``u = fx * x / z + cx`` with camera +x right,
  +y down, +z forward (the viewing direction).
- Extrinsics ``T_world_cam`` (4x4) map OpenCV camera coordinates to the world
  frame (z up, origin at the table-top centre), in metres.
- MuJoCo's own camera frame looks along -z with +y up; it is the OpenCV frame
  rotated by pi about x. Quaternions are w, x, y, z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from naf_bench.config import CameraConfig
from naf_bench.geometry import mat_to_quat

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
