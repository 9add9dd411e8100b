"""Trials end to end: pre-train (or reuse) the row's field, then run the stages of :mod:`naf_bench.eval.stages`.

One trial of a table row with a method and a seed:

1. the row's pre-training scenes are sensed and the method's field is
   pre-trained on them (cached on disk, shared by every trial of the row);
2. the demo's scene is sensed, its field built, and the demo hand's
   query-point features read from it (the optimisation target);
3. the test task's scene of this seed is sensed (sense, features), the
   method's field built around it (field), the hand optimised in it (transfer,
   paper Eq. 6-7), the restart to execute chosen (select) and lift-tested in
   the same settled scene (lift), and the trial's record made (record).

Runs of many trials (resume, worker processes, plugins) are in
:mod:`naf_bench.eval.runs`; each trial's JSON record is written atomically
(:mod:`naf_bench.eval.records`), so an interrupted run resumes without losing
or repeating a trial.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable

from naf_bench.config import BenchConfig
from naf_bench.eval import stages
from naf_bench.eval.demos import load_demo
from naf_bench.eval.experiments import Row
from naf_bench.eval.records import TrialRecord
from naf_bench.eval.stages import RowContext, SceneRequest, target_part_distance


def prepare_row(row: Row, method_name: str, cfg: BenchConfig, device: str = "cpu",
                log: Callable[[str], None] = lambda s: None) -> RowContext:
    """Pre-train (or load) the method's field on the row's scenes and compute the demo's target features."""
    from naf_bench.features.backbones import make_backbone
    from naf_bench.hand.model import hand_model_for
    from naf_bench.methods import METHODS
    from naf_bench.optim.transfer import demo_distances, demo_features

    method = METHODS.get(method_name)
    demo = load_demo(row.demo)
    backbone = make_backbone(cfg.features, device)
    hand = hand_model_for(cfg, device=device)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    pretrained = None
    if method.field_kind().needs_pretraining:
        scenes = [stages.features(stages.sense(SceneRequest(ref.task, ref.seed), cfg), backbone, cfg).features
                  for ref in row.pretrain]
        timings["sense_pretrain"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        pretrained = method.pretrain(scenes, cfg, device)
        timings["pretrain"] = time.perf_counter() - t1
        log(f"{method_name}: pre-training on {len(scenes)} scenes "
            + ("loaded from cache" if pretrained.from_cache else f"took {timings['pretrain']:.1f} s"))
    t2 = time.perf_counter()
    demo_scene = stages.features(stages.sense(SceneRequest(demo.task, demo.seed), cfg), backbone, cfg)
    # the demo's features are read once, at the demo hand: exactly, whether or not the test fields are baked
    demo_field = stages.field(demo_scene, method, pretrained, cfg, device, bake=False).field
    target = demo_features(hand, demo_field, demo.grasp.position, demo.grasp.rotation, demo.grasp.joints)
    distances = demo_distances(hand, demo_scene.features.points, demo.grasp.position, demo.grasp.rotation, demo.grasp.joints)
    timings["demo"] = time.perf_counter() - t2
    return RowContext(row, method, cfg, device, backbone, hand, demo, pretrained, target, timings, distances)


def run_trial(ctx: RowContext, seed: int, record_mcap: Path | None = None) -> TrialRecord:
    """One trial of ``ctx.row`` with ``seed``, every stage from sensing to the lift test; its record (not yet
    written). With ``record_mcap``, an MCAP recording of the lift is written there."""
    sensed = stages.sense(SceneRequest(ctx.row.test, int(seed)), ctx.cfg)
    featured = stages.features(sensed, ctx.backbone, ctx.cfg)
    scene_field = stages.field(featured, ctx.method, ctx.pretrained, ctx.cfg, ctx.device)
    transferred = stages.transfer(scene_field, ctx)
    selected = stages.select(transferred, sensed, ctx)
    distance = target_part_distance(ctx.hand, ctx.demo.target_parts, featured, selected.result)
    lifted = stages.lift(selected, sensed, record_mcap)
    record = stages.record(ctx, featured, scene_field, transferred, distance, selected, lifted)
    # after the record, so its field statistics and timings are the method's own; a ceiling has no field minimum
    if ctx.cfg.optim.field_minimum and not ctx.method.uses_ground_truth:
        from naf_bench.eval.field_minimum import field_minimum

        record = dataclasses.replace(record, field_minimum=field_minimum(scene_field, sensed, ctx, selected.result))
    return record


def sense(task_name: str, seed: int, cfg: BenchConfig, backbone):
    """Observe one scene of a task and compute its per-point features: (observation, SceneFeatures, seconds by
    stage). The sense and features stages in one call, for pictures of a record's scenes."""
    featured = stages.features(stages.sense(SceneRequest(task_name, int(seed)), cfg), backbone, cfg)
    return featured.sensed.observation, featured.features, {"sense": featured.sensed.seconds, "features": featured.seconds}
