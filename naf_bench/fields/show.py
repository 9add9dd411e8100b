"""What ``naf-bench field`` draws: a task scene's field as a PCA picture, and 2D slices of a demo hand's energy field.

NAF and SparseDFF are pre-trained on a few other seeds of the same task
(``pretrain_seeds``), through the cache.

Energy slices (paper Fig. 4): the demo hand (its joints and rotation fixed)
is moved so its palm sweeps a plane through the scene; at each position the
energy is the optimiser's feature term, the mean L1 difference between the
field's features at the moved hand's query points and the demo hand's
features in the demo scene. One slice is horizontal, at the demo palm's
height; the other vertical (x-z), through the horizontal slice's minimum.
Low energy (yellow) is where the demo transfers best.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.features.backbones import Backbone
from naf_bench.features.backproject import SceneFeatures, feature_rng, observation_features
from naf_bench.fields.base import FeatureField, Pretrained
from naf_bench.fields.pictures import field_at_points, pca_figure
from naf_bench.fields.registry import FIELDS
from naf_bench.io import atomic_write_bytes, atomic_write_json

DEFAULT_PRETRAIN_SEEDS = (1000, 1001, 1002, 1003)
"""Scene seeds of the task used to pre-train NAF and SparseDFF for `naf-bench field` (the paper uses 4 scenes)."""


def sense_task_scene(task, seed: int, cfg: BenchConfig, backbone: Backbone) -> SceneFeatures:
    """Observe one seed of a task and compute its per-point features."""
    from naf_bench.sensing.observe import observe

    return observation_features(observe(task, seed, cfg), backbone, cfg.features, feature_rng(seed))


def task_field(task, method: str, seed: int, cfg: BenchConfig, backbone: Backbone,
               pretrain_seeds: tuple[int, ...] = DEFAULT_PRETRAIN_SEEDS, device: str = "cpu"
               ) -> tuple[SceneFeatures, FeatureField, Pretrained | None]:
    """The scene of ``seed`` and its field of kind ``method``, pre-trained on ``pretrain_seeds`` when it learns."""
    kind = FIELDS.get(method)
    scene = sense_task_scene(task, seed, cfg, backbone)
    trained = None
    if kind.needs_pretraining:
        scenes = [sense_task_scene(task, s, cfg, backbone) for s in pretrain_seeds]
        trained = kind.load_or_pretrain(scenes, cfg.fields, seed=0, device=device)
    return scene, kind.build(scene, cfg.fields, trained, device), trained


@dataclasses.dataclass(frozen=True)
class DemoHand:
    """A demo grasp and the scene it was made in (task, seed): palm position (m), rotation (3x3), 22 joints (rad)."""

    name: str
    task: object
    seed: int
    position: np.ndarray
    rotation: np.ndarray
    joints: np.ndarray


def energy_slices(field: FeatureField, hand_points: np.ndarray, demo_features: torch.Tensor, palm: np.ndarray,
                  centre: np.ndarray, half_extent_m: float = 0.15, resolution: int = 32, batch_hands: int = 10) -> dict:
    """The demo hand's energy over two planes of palm positions: {"horizontal": (X, Y, E), "vertical": (X, Z, E)}.

    ``hand_points`` (Q, 3): the demo hand's query points at its palm position
    ``palm`` (3,); ``demo_features`` (1, Q, C) their features in the demo
    scene; the planes span ``centre`` +- ``half_extent_m`` (m).
    """
    offsets = np.linspace(-half_extent_m, half_extent_m, resolution)

    def energies(palms: np.ndarray) -> np.ndarray:
        out = []
        shift = torch.as_tensor(palms - palm, dtype=torch.float32)
        base = torch.as_tensor(hand_points, dtype=torch.float32)
        with torch.no_grad():
            for s in range(0, len(palms), batch_hands):
                q = base[None] + shift[s:s + batch_hands, None, :]
                out.append((field(q) - demo_features.to(q.device)).abs().mean(dim=(1, 2)).cpu().numpy())
        return np.concatenate(out)

    gx, gy = np.meshgrid(centre[0] + offsets, centre[1] + offsets, indexing="xy")
    horizontal = energies(np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, palm[2])], axis=1)).reshape(gx.shape)
    best = np.unravel_index(np.argmin(horizontal), horizontal.shape)
    y0 = gy[best]
    zs = np.linspace(max(palm[2] - half_extent_m, 0.0), palm[2] + half_extent_m, resolution)
    vx, vz = np.meshgrid(centre[0] + offsets, zs, indexing="xy")
    vertical = energies(np.stack([vx.ravel(), np.full(vx.size, y0), vz.ravel()], axis=1)).reshape(vx.shape)
    return {"horizontal": (gx, gy, horizontal, palm[2]), "vertical": (vx, vz, vertical, y0)}


def energy_figure(slices: dict, cloud: np.ndarray, title: str, demo_palm: np.ndarray | None = None) -> bytes:
    """PNG of the two energy slices, the cloud's points near each plane in black (yellow = low energy)."""
    from naf_bench.viz import figure_png_bytes, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), dpi=100)
    for ax, (name, (a, b, e, level)), (ia, ib, ic, label) in zip(
            axes, slices.items(), [(0, 1, 2, ("x (m)", "y (m)", "z")), (0, 2, 1, ("x (m)", "z (m)", "y"))]):
        im = ax.pcolormesh(a, b, e, cmap="viridis_r", shading="auto")
        near = np.abs(cloud[:, ic] - level) < 0.015
        ax.scatter(cloud[near, ia], cloud[near, ib], s=0.5, c="k", alpha=0.6, linewidths=0)
        k = np.unravel_index(np.argmin(e), e.shape)
        ax.scatter([a[k]], [b[k]], marker="*", s=160, c="r", edgecolors="w", label="lowest energy")
        if demo_palm is not None:
            ax.scatter([demo_palm[ia]], [demo_palm[ib]], marker="x", s=80, c="m", label="demo palm (same scene)")
        ax.set_xlim(a.min(), a.max())
        ax.set_ylim(b.min(), b.max())
        ax.set_xlabel(label[0])
        ax.set_ylabel(label[1])
        ax.set_aspect("equal")
        ax.set_title(f"{name} slice of palm positions, {label[2]} = {level:.3f} m; cloud within 1.5 cm", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.colorbar(im, ax=ax, label="feature energy (mean L1)", shrink=0.85)
    fig.suptitle(title)
    fig.tight_layout()
    return figure_png_bytes(fig)


def write_field_pictures(task, method: str, seed: int, cfg: BenchConfig, backbone: Backbone, out_dir: Path,
                         pretrain_seeds: tuple[int, ...] = DEFAULT_PRETRAIN_SEEDS, device: str = "cpu",
                         demo: DemoHand | None = None) -> list[Path]:
    """Write ``field_pca.png``, ``field.json`` (what was built, sizes, timings) and, given a demo,
    ``energy_slices.png`` into ``out_dir``."""
    start = time.perf_counter()
    scene, field, trained = task_field(task, method, seed, cfg, backbone, pretrain_seeds, device)
    built_s = time.perf_counter() - start
    through = field_at_points(field, scene.points)
    title = (f"{task.name} seed {seed}: {method} field, {cfg.features.backbone} features "
             f"(C = {field.dim}), {len(scene)} points")
    atomic_write_bytes(out_dir / "field_pca.png", pca_figure(scene.points, scene.fused_features, through, title))
    summary = {
        "task": task.name, "seed": seed, "method": method, "backbone": cfg.features.backbone,
        "feature_dim": field.dim, "scene_points": len(scene), "support_points": len(field.support_points),
        "pretrain_seeds": list(pretrain_seeds) if trained is not None else [],
        "seconds_to_build": round(built_s, 3),
        "fields_config": dataclasses.asdict(cfg.fields), "features_config": dataclasses.asdict(cfg.features),
    }
    if trained is not None:
        losses = trained.log.get("losses", [])
        summary["pretraining"] = {
            "from_cache": trained.from_cache, "cache_path": str(trained.cache_path) if trained.cache_path else None,
            "seconds": trained.log.get("seconds"), "first_loss": losses[0] if losses else None,
            "last_loss": losses[-1] if losses else None, "keypoints": trained.log.get("keypoints"),
        }
    written = [out_dir / "field_pca.png", out_dir / "field.json"]
    if demo is not None:
        from naf_bench.hand.model import hand_model_for

        hand = hand_model_for(cfg)
        same = demo.task.name == task.name and demo.seed == seed
        demo_scene = scene if same else sense_task_scene(demo.task, demo.seed, cfg, backbone)
        demo_field = field if same else FIELDS.get(method).build(demo_scene, cfg.fields, trained, device)
        params = hand.pack(np.asarray(demo.position)[None], np.asarray(demo.rotation)[None], np.asarray(demo.joints)[None])
        with torch.no_grad():
            hand_points = hand.query_points(hand.forward(params))[0].float().numpy()
            demo_features = demo_field(torch.as_tensor(hand_points)[None])
        t0 = time.perf_counter()
        centre = scene.points.mean(axis=0)
        slices = energy_slices(field, hand_points, demo_features, np.asarray(demo.position, np.float64), centre)
        title = (f"{method} energy of demo {demo.name} ({demo.task.name} seed {demo.seed}) in {task.name} seed {seed}, "
                 f"{cfg.features.backbone} features")
        atomic_write_bytes(out_dir / "energy_slices.png",
                           energy_figure(slices, scene.points, title, np.asarray(demo.position) if same else None))
        summary["energy_slices"] = {"demo": demo.name, "demo_task": demo.task.name, "demo_seed": demo.seed,
                                    "seconds": round(time.perf_counter() - t0, 3),
                                    "min": {k: float(v[2].min()) for k, v in slices.items()},
                                    "max": {k: float(v[2].max()) for k, v in slices.items()}}
        written.append(out_dir / "energy_slices.png")
    atomic_write_json(out_dir / "field.json", summary)
    return written
