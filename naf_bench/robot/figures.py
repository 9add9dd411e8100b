"""Pictures of the robot: a free camera's view of a world with it, the UR10e + Shadow Hand at the table,
and the hand's 500 query points.

``naf-bench robot-figures`` writes both to ``results/figures/``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.hand.constants import FINGER_LINKS
from naf_bench.io import atomic_write_bytes, ensure_writable_dir
from naf_bench.robot.arm_ik import ArmIK
from naf_bench.robot.model import ROBOT_GEOM_GROUP, RobotIndex, robot_attacher
from naf_bench.scene.tasks import PrimitivesTask
from naf_bench.scene.world import build_world
from naf_bench.viz import figure_png_bytes, pyplot

PALM_DOWN_FINGERS_X = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""Palm rotation with the palm facing down (-z) and the fingers along +x."""


def free_camera(lookat=(-0.25, 0.0, 0.15), distance_m: float = 2.4, azimuth_deg: float = -125.0,
                elevation_deg: float = -22.0) -> mujoco.MjvCamera:
    """A free camera looking at ``lookat`` (world frame, m) from ``distance_m``; the defaults show the whole robot."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance = distance_m
    camera.azimuth = azimuth_deg
    camera.elevation = elevation_deg
    return camera


def robot_view_option() -> mujoco.MjvOption:
    """Geom groups of a picture: table, objects and the robot's visual geoms (group 5); collision geoms hidden."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    for group in (0, 1, 2, ROBOT_GEOM_GROUP):
        option.geomgroup[group] = 1
    return option


def render_free_camera(model: mujoco.MjModel, data: mujoco.MjData, width_px: int = 960, height_px: int = 720,
                       **view) -> np.ndarray:
    """RGB image (H, W, 3) of a compiled world from :func:`free_camera` (``view``: its arguments)."""
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width_px)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height_px)
    with mujoco.Renderer(model, height_px, width_px) as renderer:
        renderer.update_scene(data, camera=free_camera(**view), scene_option=robot_view_option())
        return renderer.render().copy()


def robot_figure_png(cfg: BenchConfig) -> bytes:
    """The robot over the primitives scene, palm down 15 cm above the table centre (IK), from two free cameras."""
    scene = PrimitivesTask(name="primitives", description="").sample_scene(np.random.default_rng(0))
    world = build_world(scene, cfg.world, cfg.camera, robot_attacher(cfg.robot))
    world.settle(0.5)
    target = np.array([0.0, 0.0, 0.15])
    result = ArmIK(world.model, cfg.robot).solve(target, PALM_DOWN_FINGERS_X)
    if not result.ok:
        raise RuntimeError(f"the picture's pose is unreachable: {result.reason}")
    index = RobotIndex.from_model(world.model)
    fingers = np.zeros(22)
    index.set_joints(world.data, result.arm_qpos, fingers)
    mujoco.mj_forward(world.model, world.data)
    views = [
        ("oblique, from +x +y", dict(lookat=(-0.3, 0.0, 0.25), distance_m=2.6, azimuth_deg=-120.0, elevation_deg=-20.0)),
        ("side, from -y (base at left)", dict(lookat=(-0.3, 0.0, 0.25), distance_m=2.4, azimuth_deg=90.0, elevation_deg=-8.0)),
    ]
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), dpi=100)
    for ax, (title, view) in zip(axes, views):
        ax.imshow(render_free_camera(world.model, world.data, width_px=800, height_px=620, **view))
        ax.set_title(title, fontsize=10)
        ax.axis("off")
    fig.suptitle(
        f"UR10e + Shadow Hand, base at ({cfg.robot.base_x_m:.2f}, {cfg.robot.base_y_m:.2f}, {cfg.robot.base_z_m:.2f}) m; "
        f"palm 15 cm above the table centre by IK (error {result.position_error_m * 1000:.3f} mm)",
        fontsize=10,
    )
    fig.tight_layout()
    return figure_png_bytes(fig)


def query_points_figure_png(cfg: BenchConfig) -> bytes:
    """The hand's query points in the canonical pose, coloured by link, from three sides (palm frame)."""
    import torch

    from naf_bench.hand.model import hand_model_for

    hand = hand_model_for(cfg, dtype=torch.float64)
    state = hand.forward(hand.pack(torch.zeros(1, 3), torch.eye(3)[None], torch.zeros(1, 22)))
    points = hand.query_points(state)[0].numpy()
    link = hand.query_link.numpy()
    names = hand.geometry.link_names
    plt = pyplot()
    # one hue a finger, darker towards the tip; the palm grey
    hues = {"ff": "Reds", "mf": "Oranges", "rf": "Greens", "lf": "Blues", "th": "Purples"}
    colour = {0: (0.45, 0.45, 0.45, 1.0)}
    for finger, links in FINGER_LINKS.items():
        shades = plt.get_cmap(hues[finger])(np.linspace(0.35, 0.95, len(links)))
        for name, shade in zip(links, shades):
            colour[names.index(name)] = tuple(shade)
    used = sorted(set(link.tolist()))
    fig = plt.figure(figsize=(14, 5.6), dpi=100)
    ax3d = fig.add_subplot(1, 3, 1, projection="3d")
    for li in used:
        sel = link == li
        ax3d.scatter(points[sel, 0], points[sel, 1], points[sel, 2], s=6, color=colour[li], depthshade=False, label=f"{names[li].split(':')[1]} ({sel.sum()})")
    ax3d.view_init(elev=20, azim=-60)
    ax3d.set_box_aspect(np.ptp(points, axis=0) + 1e-3)
    ax3d.set_title("oblique", fontsize=9)
    ax3d.set_xlabel("x (m)", fontsize=8)
    ax3d.set_ylabel("y (m)", fontsize=8)
    ax3d.set_zlabel("z (m)", fontsize=8)
    ax3d.tick_params(labelsize=6)
    for k, (a, b, title) in enumerate([(0, 2, "palm side, from -y (thumb +x on the right)"), (1, 2, "from the thumb side (+x): the palm faces -y, left")]):
        ax = fig.add_subplot(1, 3, k + 2)
        for li in used:
            sel = link == li
            ax.scatter(points[sel, a], points[sel, b], s=6, color=colour[li])
        ax.set_aspect("equal")
        ax.set_xlabel(("x", "y")[k] + " (m)")
        ax.set_ylabel("z (m), along the fingers")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    handles, labels = ax3d.get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=7, markerscale=2, title="link (points)")
    fig.suptitle(
        f"{len(points)} hand query points in the canonical pose (palm frame), area-proportional, "
        f"distal x{cfg.hand.distal_weight:g}, middle x{cfg.hand.middle_weight:g} (seed {cfg.hand.query_point_seed})",
        fontsize=10,
    )
    fig.subplots_adjust(left=0.02, right=0.86, top=0.88, bottom=0.08, wspace=0.25)
    return figure_png_bytes(fig)


def write_robot_figures(cfg: BenchConfig, out_dir: str | Path) -> list[Path]:
    """Write ``robot.png`` and ``hand_query_points.png`` into ``out_dir``."""
    out = ensure_writable_dir(out_dir)
    written = []
    for name, make in (("robot.png", robot_figure_png), ("hand_query_points.png", query_points_figure_png)):
        path = out / name
        atomic_write_bytes(path, make(cfg))
        written.append(path)
    return written
