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
class PartSurfaces:
    """The scene objects' labelled visual surfaces as the simulator knows them, world frame: one sample a mesh
    triangle (its centroid, weighted by its area), each object's part meshes moved by its true pose.

    Ground truth of the same kind as a view's ``object_id`` and ``part_id`` images (ids alike), and like them only
    for backbones that stand in for a model (the synthetic backbone's part frames); a real camera has none."""

    points: np.ndarray
    """(M, 3) float64 triangle centroids, world frame (m)."""
    areas: np.ndarray
    """(M,) float64 triangle areas (m^2)."""
    object_ids: np.ndarray
    """(M,) int32 scene object ids (i >= 1 scene object i), as in :attr:`RGBDView.object_id`."""
    part_ids: np.ndarray
    """(M,) int16 part ids, as in :attr:`RGBDView.part_id`."""


@dataclass(frozen=True)
class RGBDView:
    """One camera's aligned images.

    ``rgb`` (H, W, 3) uint8; ``depth`` (H, W) float32 z-depth in m, 0 invalid;
    ``object_id`` (H, W) int32 (-1 background or robot, 0 table, i >= 1 scene
    object i); ``part_id`` (H, W) int16 (index into the part vocabulary);
    ``surfaces``: the scene's labelled surfaces (:class:`PartSurfaces`, the same for every view of a scene) where
    the simulator attached them (:func:`naf_bench.sensing.observe.observe_scene` does), else None.
    """

    camera: CameraPose
    rgb: np.ndarray
    depth: np.ndarray
    object_id: np.ndarray
    part_id: np.ndarray
    surfaces: PartSurfaces | None = None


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


def set_depth_range(model: mujoco.MjModel, cfg: CameraConfig) -> None:
    """Near and far clipping planes of ``model``'s renders for the cameras ``cfg`` (in units of the model extent, as
    MuJoCo keeps them); depth precision depends on them."""
    model.vis.map.znear = cfg.near_m / model.stat.extent
    model.vis.map.zfar = (cfg.max_depth_m + 1.0) / model.stat.extent


class _Offscreen:
    """An offscreen GL context, MuJoCo render context and scene for one model (MUJOCO_GL picks the GL backend).

    :class:`mujoco.Renderer` reads one buffer a render, so RGB, depth and segmentation cost three renders a camera;
    here a segmentation render is read with its depth in one call (MuJoCo's renderer draws depth in segmentation
    mode too, for its precision far away), two renders a camera. Depth is linearised as :class:`mujoco.Renderer`
    does it (reversed z, float32 projection coefficients), so the images are the same to the bit
    (tests/test_sensing_cache.py checks it against :class:`mujoco.Renderer`)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        self.model = model
        self.width, self.height = width, height
        self.gl = mujoco.GLContext(width, height)
        self.gl.make_current()
        self.context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.context)
        self.context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self.scene = mujoco.MjvScene(model, maxgeom=10000)
        self.rect = mujoco.MjrRect(0, 0, width, height)

    def close(self) -> None:
        if self.context is not None:
            self.gl.make_current()
            self.context.free()
            self.context = None
            self.gl.free()

    def update(self, data: mujoco.MjData, camera_name: str, option: mujoco.MjvOption) -> None:
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = self.model.camera(camera_name).id
        mujoco.mjv_updateScene(self.model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)

    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8 colour image of the updated scene."""
        self.gl.make_current()
        out = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_render(self.rect, self.scene, self.context)
        mujoco.mjr_readPixels(out, None, self.rect, self.context)
        return np.flipud(out).copy()

    def depth_and_segmentation(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) float32 z-depth (m) and (H, W, 2) int32 (object id, object type) of the updated scene, one render."""
        self.gl.make_current()
        flags = self.scene.flags.copy()
        try:
            self.scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            self.scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
            ids = np.empty((self.height, self.width, 3), dtype=np.uint8)
            raw = np.empty((self.height, self.width), dtype=np.float32)
            mujoco.mjr_render(self.rect, self.scene, self.context)
            mujoco.mjr_readPixels(ids, raw, self.rect, self.context)
        finally:
            np.copyto(self.scene.flags, flags)
        extent = self.model.stat.extent
        znear = np.float32(self.model.vis.map.znear * extent)
        zfar = np.float32(self.model.vis.map.zfar * extent)
        # MuJoCo's renderer's arithmetic step for step (float32 coefficients as glFrustum's, float64 division)
        c_coef = -(zfar + znear) / (zfar - znear)
        d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
        c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
        d_coef = np.float32(-0.5) * d_coef
        depth = (d_coef / (raw.astype(np.float64) + c_coef)).astype(np.float32)
        image3 = ids.astype(np.uint32)
        segid = image3[:, :, 0] + image3[:, :, 1] * (2**8) + image3[:, :, 2] * (2**16)
        ngeom = self.scene.ngeom
        lookup = np.full((ngeom + 1, 2), -1, dtype=np.int32)  # segment id 0 is the background
        visible = [g for g in self.scene.geoms[:ngeom] if g.segid != -1]
        lookup[np.array([g.segid + 1 for g in visible], dtype=np.int64), 0] = [g.objid for g in visible]
        lookup[np.array([g.segid + 1 for g in visible], dtype=np.int64), 1] = [g.objtype for g in visible]
        return np.flipud(depth).copy(), np.flipud(lookup[segid]).copy()


class Cameras:
    """Offscreen renderer for the four corner cameras of a compiled world (MUJOCO_GL=egl)."""

    def __init__(self, world, cfg: CameraConfig):
        self.world = world
        self.cfg = cfg
        self.poses = camera_layout(cfg)
        set_depth_range(world.model, cfg)
        self._renderer = _Offscreen(world.model, cfg.width_px, cfg.height_px)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for group in (0, 1, 2):  # table, object visuals; not the collision pieces (group 3)
            self._option.geomgroup[group] = 1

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
        for pose in self.poses:
            r.update(self.world.data, pose.name, self._option)
            rgb = r.rgb()
            depth, seg = r.depth_and_segmentation()
            views.append(self.view(pose, rgb, depth, seg, noise, rng))
        return views

    def render_three_pass(self, noise: DepthNoiseConfig, rng: np.random.Generator) -> list[RGBDView]:
        """The reference :meth:`render` is checked against: :class:`mujoco.Renderer`, one render each for RGB,
        depth and segmentation (slower; tests and benchmarks only)."""
        r = mujoco.Renderer(self.world.model, self.cfg.height_px, self.cfg.width_px)
        views = []
        try:
            for pose in self.poses:
                r.update_scene(self.world.data, camera=pose.name, scene_option=self._option)
                rgb = r.render().copy()
                r.enable_depth_rendering()
                r.update_scene(self.world.data, camera=pose.name, scene_option=self._option)
                depth = r.render().astype(np.float32)
                r.disable_depth_rendering()
                r.enable_segmentation_rendering()
                r.update_scene(self.world.data, camera=pose.name, scene_option=self._option)
                seg = r.render()
                r.disable_segmentation_rendering()
                views.append(self.view(pose, rgb, depth, seg, noise, rng))
        finally:
            r.close()
        return views

    def view(self, pose: CameraPose, rgb: np.ndarray, depth: np.ndarray, seg: np.ndarray, noise: DepthNoiseConfig,
             rng: np.random.Generator) -> RGBDView:
        """One camera's :class:`RGBDView` from its raw renders (depth in m, segmentation (object id, object type))."""
        depth[(depth >= self.cfg.max_depth_m) | (depth <= self.cfg.near_m)] = 0.0
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        object_id = np.where(geom >= 0, self.world.geom_object_id[np.clip(geom, 0, None)], BACKGROUND_OBJECT_ID).astype(np.int32)
        part = np.where(geom >= 0, self.world.geom_part_id[np.clip(geom, 0, None)], 0).astype(np.int16)
        depth = apply_depth_noise(depth, noise, rng)
        return RGBDView(pose, rgb, depth, object_id, part)
