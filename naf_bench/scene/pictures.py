"""Pictures of settled scenes: a free camera from the arm's side, RGB and parts in their vocabulary colours."""

from __future__ import annotations

import mujoco
import numpy as np

from naf_bench.objects.parts import PART_NAMES
from naf_bench.scene.settle import object_surface_world
from naf_bench.scene.world import BACKGROUND_OBJECT_ID, TABLE_OBJECT_ID, World


def _view_camera(world: World, azimuth_deg: float, elevation_deg: float) -> mujoco.MjvCamera:
    pts = np.concatenate([object_surface_world(world, p.model.name)[0] for p in world.scene.objects])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (lo + hi) / 2
    cam.distance = max(float(np.linalg.norm(hi - lo)) * 1.35, 0.35)
    cam.azimuth, cam.elevation = azimuth_deg, elevation_deg
    return cam


def render_views(world: World, width: int = 400, height: int = 300, azimuth_deg: float = 25.0,
                 elevation_deg: float = -35.0) -> tuple[np.ndarray, np.ndarray]:
    """RGB and part-coloured images (H, W, 3) of a world from a free camera.

    Azimuth 0 looks along +x, i.e. from the arm's side of the table. In the
    part image each object part has its vocabulary colour (distractors grey),
    the table is dark.
    """
    from naf_bench.objects.gallery import part_colour

    cam = _view_camera(world, azimuth_deg, elevation_deg)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[0] = option.geomgroup[1] = 1
    palette = np.array([part_colour(name)[:3] for name in PART_NAMES]) * 255
    with mujoco.Renderer(world.model, height, width) as r:
        r.update_scene(world.data, camera=cam, scene_option=option)
        rgb = r.render().copy()
        r.enable_segmentation_rendering()
        r.update_scene(world.data, camera=cam, scene_option=option)
        seg = r.render()
    geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
    obj = np.where(geom >= 0, world.geom_object_id[np.clip(geom, 0, None)], BACKGROUND_OBJECT_ID)
    part = np.where(geom >= 0, world.geom_part_id[np.clip(geom, 0, None)], 0)
    parts = np.full(rgb.shape, 255, dtype=np.uint8)
    parts[obj == TABLE_OBJECT_ID] = (70, 70, 75)
    placed = obj > TABLE_OBJECT_ID  # scene objects count from 1
    parts[placed] = palette[part[placed]].astype(np.uint8)
    return rgb, parts


def scene_picture_png(panels: list[tuple[str, World]], title: str = "") -> bytes:
    """PNG: per panel a caption, the RGB view from the arm's side and the part-coloured view."""
    from naf_bench.viz import figure_png_bytes, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(2, len(panels), figsize=(3.4 * len(panels) + 0.4, 5.6), dpi=100, squeeze=False)
    for col, (caption, world) in enumerate(panels):
        rgb, parts = render_views(world)
        for row, img in enumerate((rgb, parts)):
            ax = axes[row, col]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
        axes[0, col].set_title(caption, fontsize=9)
    axes[0, 0].set_ylabel("RGB (camera on the arm's side, -x)", fontsize=8)
    axes[1, 0].set_ylabel("parts in vocabulary colours, distractors grey", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return figure_png_bytes(fig)


def settled_scenes_png(refs, cfg, title: str = "") -> bytes:
    """:func:`scene_picture_png` of the settled scene of every (task, seed) in ``refs`` (a panel each)."""
    from naf_bench.scene.tasks import scene_for
    from naf_bench.scene.world import build_world

    panels = [(f"{task.name}:{seed}", build_world(scene_for(task, seed, cfg.world), cfg.world, cfg.camera)) for task, seed in refs]
    return scene_picture_png(panels, title=title)
