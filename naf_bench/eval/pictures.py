"""Pictures of trials: a transfer (paper Fig. 3 and 5) from its stored record and re-sensed scenes; a demo's grasp and lift."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.eval.demos import load_demo
from naf_bench.eval.records import read_record
from naf_bench.lift.protocol import Grasp, LiftTest
from naf_bench.objects.parts import PART_NAMES
from naf_bench.robot.figures import render_free_camera
from naf_bench.viz import figure_png_bytes, pyplot, set_cube_limits

_PART_COLOURS = np.array([[0.6, 0.6, 0.6]] + [list(c) for c in __import__("matplotlib").colormaps["tab20"](np.linspace(0, 1, 20))[:, :3]])


def _part_colours(part_ids: np.ndarray) -> np.ndarray:
    return _PART_COLOURS[np.asarray(part_ids) % len(_PART_COLOURS)]


def hand_points(hand, position, rotation, joints) -> np.ndarray:
    params = hand.pack(np.asarray(position)[None], np.asarray(rotation)[None], np.asarray(joints)[None])
    with torch.no_grad():
        return hand.query_points(hand.forward(params))[0].double().numpy()


def _panel(ax, cloud_pts, cloud_cols, hand_pts, title, trajectory=None):
    ax.scatter(cloud_pts[:, 0], cloud_pts[:, 1], cloud_pts[:, 2], c=cloud_cols, s=0.8, depthshade=False, linewidths=0)
    ax.scatter(hand_pts[:, 0], hand_pts[:, 1], hand_pts[:, 2], c="#2b5cd6", s=2.0, depthshade=False, linewidths=0)
    if trajectory is not None and len(trajectory):
        t = np.asarray(trajectory)
        ax.plot(t[:, 0], t[:, 1], t[:, 2], color="#2e9e57", lw=1.5)
        ax.scatter(t[:, 0], t[:, 1], t[:, 2], c=np.linspace(0.3, 1.0, len(t)), cmap="Greens", s=6, depthshade=False)
    set_cube_limits(ax, np.concatenate([cloud_pts, hand_pts]), floor_z=-0.01)
    ax.view_init(elev=25, azim=-120)
    ax.set_title(title, fontsize=9)
    ax.set_xticklabels([])
    ax.set_yticklabels([])
    ax.set_zticklabels([])


def transfer_figure(record_file: Path, cfg: BenchConfig) -> bytes:
    """PNG of one trial: demo (left) and transferred grasp with the palm's optimisation path (right)."""
    from naf_bench.features.backbones import make_backbone
    from naf_bench.eval.trials import sense
    from naf_bench.hand.model import hand_model_for

    rec = read_record(record_file)
    demo = load_demo(rec["demo"])
    hand = hand_model_for(cfg)
    backbone = make_backbone(cfg.features)
    _, demo_feats, _ = sense(demo.task, demo.seed, cfg, backbone)
    _, test_feats, _ = sense(rec["test_task"], rec["seed"], cfg, backbone)
    demo_hand = hand_points(hand, demo.grasp.position, demo.grasp.rotation, demo.grasp.joints)
    g = rec["grasp"]
    test_hand = hand_points(hand, g["position"], g["rotation"], g["joints"])
    plt = pyplot()
    fig = plt.figure(figsize=(10, 4.8), dpi=100)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    _panel(ax, demo_feats.points, _part_colours(demo_feats.part_ids), demo_hand, f"demo {demo.name} ({', '.join(demo.target_parts)})")
    ax = fig.add_subplot(1, 2, 2, projection="3d")
    outcome = rec.get("outcome", "no lift test")
    _panel(ax, test_feats.points, _part_colours(test_feats.part_ids), test_hand,
           f"{rec['method']} in {rec['test_task']} seed {rec['seed']}: {outcome}", rec["optimisation"].get("palm_trajectory"))
    parts = sorted({int(p) for p in np.concatenate([demo_feats.part_ids, test_feats.part_ids])})
    handles = [plt.Line2D([], [], ls="", marker="o", color=_PART_COLOURS[p % len(_PART_COLOURS)], label=PART_NAMES[p]) for p in parts]
    handles += [plt.Line2D([], [], ls="", marker="o", color="#2b5cd6", label="hand query points"),
                plt.Line2D([], [], color="#2e9e57", label="palm trajectory")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=7, frameon=False)
    fig.suptitle(rec["row"], fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    return figure_png_bytes(fig)


def demo_picture(lift: LiftTest, grasp: Grasp, title: str) -> bytes:
    """Two panels: the grasp pose (placed kinematically) and the end of the hold (after a fresh lift test)."""
    target_pos = lift.world.data.xpos[lift.world.model.body(lift.target).id].copy()
    panels = []
    lift.pose_kinematically(grasp)
    panels.append(("grasp pose", render_free_camera(lift.world.model, lift.world.data, lookat=target_pos, distance_m=0.7,
                                                    azimuth_deg=60, elevation_deg=-35, width_px=480, height_px=400)))
    result = lift.run(grasp)
    end = lift.world.data.xpos[lift.world.model.body(lift.target).id].copy()
    panels.append((f"after lift and hold: {result.outcome}", render_free_camera(
        lift.world.model, lift.world.data, lookat=end, distance_m=0.8, azimuth_deg=60, elevation_deg=-20, width_px=480, height_px=400)))
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.3), dpi=100)
    for ax, (name, image) in zip(axes, panels):
        ax.imshow(image)
        ax.set_title(name, fontsize=10)
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    return figure_png_bytes(fig)
