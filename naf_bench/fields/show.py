"""What ``naf-bench field`` draws: a task scene's field as a PCA picture (and, once a demo grasp exists, energy slices).

NAF and SparseDFF are pre-trained on a few other seeds of the same task
(``pretrain_seeds``), through the cache, unless the caller passes its own
scenes.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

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
    from naf_bench.sim.sensing import observe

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


def write_field_pictures(task, method: str, seed: int, cfg: BenchConfig, backbone: Backbone, out_dir: Path,
                         pretrain_seeds: tuple[int, ...] = DEFAULT_PRETRAIN_SEEDS, device: str = "cpu") -> list[Path]:
    """Write ``field_pca.png`` and ``field.json`` (what was built, sizes, timings) into ``out_dir``."""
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
    atomic_write_json(out_dir / "field.json", summary)
    return [out_dir / "field_pca.png", out_dir / "field.json"]
