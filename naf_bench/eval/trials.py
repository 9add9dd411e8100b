"""Trials end to end: sense the scenes, pre-train (or reuse) the field, transfer the demo grasp, lift-test it.

One trial of a table row with a method and a seed:

1. the row's pre-training scenes are sensed and the method's field is
   pre-trained on them (cached on disk, shared by every trial of the row);
2. the demo's scene is sensed, its field built, and the demo hand's
   query-point features read from it (the optimisation target);
3. the test task's scene of this seed is sampled, settled and sensed;
4. the hand is optimised in the test scene's field (paper Eq. 6-7);
5. the winning grasp is executed by the lift test in the same settled scene.

Each trial writes one JSON record atomically (:mod:`naf_bench.eval.records`),
so an interrupted run resumes without losing or repeating a trial.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.demos import Demo, load_demo
from naf_bench.eval.experiments import Row
from naf_bench.eval.records import read_record, record_path, software_versions, write_record
from naf_bench.io import to_json
from naf_bench.objects.parts import PART_NAMES


def config_hash(cfg: BenchConfig) -> str:
    """Short SHA-256 of the whole configuration (records of different settings never mix)."""
    return hashlib.sha256(to_json(dataclasses.asdict(cfg), indent=None).encode()).hexdigest()[:16]


def sense(task_name: str, seed: int, cfg: BenchConfig, backbone):
    """Observe one scene of a task and compute its per-point features: (observation, SceneFeatures, seconds by stage)."""
    from naf_bench.features.backproject import feature_rng, observation_features
    from naf_bench.sensing.observe import observe
    from naf_bench.scene.tasks import TASKS

    t0 = time.perf_counter()
    obs = observe(TASKS.get(task_name), seed, cfg)
    t1 = time.perf_counter()
    feats = observation_features(obs, backbone, cfg.features, feature_rng(seed))
    return obs, feats, {"sense": t1 - t0, "features": time.perf_counter() - t1}


@dataclass
class RowContext:
    """Everything the trials of one (row, method) share."""

    row: Row
    method: object
    cfg: BenchConfig
    device: str
    backbone: object
    hand: object
    demo: Demo
    pretrained: object
    demo_features: torch.Tensor
    """(1, Q, C) the demo hand's query-point features in the demo scene's field."""
    prepare_s: dict


def prepare_row(row: Row, method_name: str, cfg: BenchConfig, device: str = "cpu", log: Callable[[str], None] = lambda s: None) -> RowContext:
    """Pre-train (or load) the method's field on the row's scenes and compute the demo's target features."""
    from naf_bench.features.backbones import make_backbone
    from naf_bench.hand.model import hand_model_for
    from naf_bench.methods import METHODS
    from naf_bench.optim.transfer import demo_features

    method = METHODS.get(method_name)
    demo = load_demo(row.demo)
    backbone = make_backbone(cfg.features, device)
    hand = hand_model_for(cfg, device=device)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    pretrained = None
    if method.field_kind().needs_pretraining:
        scenes = [sense(ref.task, ref.seed, cfg, backbone)[1] for ref in row.pretrain]
        timings["sense_pretrain"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        pretrained = method.pretrain(scenes, cfg, device)
        timings["pretrain"] = time.perf_counter() - t1
        log(f"{method_name}: pre-training on {len(scenes)} scenes " + ("loaded from cache" if pretrained.from_cache else f"took {timings['pretrain']:.1f} s"))
    t2 = time.perf_counter()
    _, demo_scene_feats, _ = sense(demo.task, demo.seed, cfg, backbone)
    demo_field = method.build_field(demo_scene_feats, cfg, pretrained, device)
    target = demo_features(hand, demo_field, demo.grasp.position, demo.grasp.rotation, demo.grasp.joints)
    timings["demo"] = time.perf_counter() - t2
    return RowContext(row, method, cfg, device, backbone, hand, demo, pretrained, target, timings)


def run_trial(ctx: RowContext, seed: int, record_mcap: Path | None = None, lift: bool = True) -> dict:
    """One trial of ``ctx.row`` with ``seed``; the record (not yet written)."""
    from naf_bench.lift.protocol import Grasp, LiftTest

    cfg = ctx.cfg
    timings: dict[str, float] = {}
    obs, feats, t = sense(ctx.row.test, seed, cfg, ctx.backbone)
    timings.update(t)
    scene = obs.world.scene
    t0 = time.perf_counter()
    field = ctx.method.build_field(feats, cfg, ctx.pretrained, ctx.device)
    timings["field"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    generator = torch.Generator().manual_seed(int(seed))
    opt = ctx.method.transfer(ctx.hand, field, ctx.demo_features, feats.points, cfg, generator)
    timings["optimise"] = time.perf_counter() - t0
    lowest_energy_restart = opt.best_restart
    test, selection = None, None
    if lift:
        test = LiftTest(scene, scene.target, ctx.demo.target_parts, cfg)
        if cfg.optim.reachable_restart:
            t0 = time.perf_counter()
            opt, selection = choose_reachable(ctx.hand, opt, test)
            timings["select"] = time.perf_counter() - t0
    target_distance = target_part_distance(ctx, feats, opt, scene)
    record = {
        "row": ctx.row.name,
        "table": ctx.row.table,
        "method": ctx.method.name,
        "seed": int(seed),
        "test_task": ctx.row.test,
        "demo": ctx.demo.name,
        "target": scene.target,
        "target_parts": list(ctx.demo.target_parts),
        "pretrain": [str(r) for r in ctx.row.pretrain],
        "backbone": cfg.features.backbone,
        "grasp": {"position": opt.position, "rotation": opt.rotation, "joints": opt.joints},
        "optimisation": {"energy": opt.energy, "terms": opt.terms, "restart_energies": opt.restart_energies,
                         "best_restart": opt.best_restart, "lowest_energy_restart": lowest_energy_restart,
                         "reachability_by_restart": selection,
                         "palm_trajectory": [p[opt.best_restart, :3] for p in opt.trajectory]},
        "query_to_target_part_m": target_distance,
        "scene_points": len(feats),
        "versions": software_versions(),
        "config_hash": config_hash(cfg),
        "config": dataclasses.asdict(cfg),
        "torch_threads": torch.get_num_threads(),
    }
    if not lift:
        record["timings_s"] = timings
        return record
    t0 = time.perf_counter()
    recording = None
    if record_mcap is not None:
        from naf_bench.eval.recording import TrialRecording
        from naf_bench.hand.constants import HAND_JOINTS
        from naf_bench.robot.model import ARM_JOINTS

        recording = TrialRecording(joint_names=list(ARM_JOINTS + HAND_JOINTS))
        recording.cloud_points, recording.cloud_colors = obs.cloud.points, obs.cloud.colors
    result = test.run(Grasp(opt.position, opt.rotation, opt.joints), recording=recording)
    if recording is not None:
        recording.write(record_mcap)
    timings["lift"] = time.perf_counter() - t0
    timings["lift_detail"] = result.timings_s
    record.update({"outcome": result.outcome, "success": result.success, "lift_success": result.lift_success,
                   "semantic_success": result.semantic_success, "reason": result.reason, "measures": result.measures,
                   "timings_s": timings})
    return record


def choose_reachable(hand, opt, test) -> tuple[object, list[dict]]:
    """The lowest-energy restart whose poses the arm reaches (``optim.reachable_restart``), and what was checked.

    Restarts are tried lowest energy first and the first reachable one wins; if none is, the lowest-energy restart
    stays the winner (and the lift test will record it as unreachable).
    """
    from naf_bench.optim.transfer import restarts_by_energy, select_restart
    from naf_bench.lift.protocol import Grasp, reachable

    checked = []
    for index in restarts_by_energy(opt):
        candidate = select_restart(hand, opt, index)
        reasons = test.reachability(Grasp(candidate.position, candidate.rotation, candidate.joints))
        checked.append({"restart": index, "energy": candidate.energy, "reachability": reasons})
        if reachable(reasons):
            return candidate, checked
    return opt, checked


def target_part_distance(ctx: RowContext, feats, opt, scene) -> float | None:
    """Mean distance (m) from the final hand's query points to the nearest test-cloud point on the demo's target part
    of the target object (the paper's ablation metric, Fig. 6); None if the cloud shows no such point."""
    target_id = scene.object_index(scene.target) if scene.target else None
    wanted = np.isin(feats.part_ids, [PART_NAMES.index(p) for p in ctx.demo.target_parts])
    if target_id is not None:
        wanted &= feats.object_ids == target_id
    if not wanted.any():
        return None
    with torch.no_grad():
        q = ctx.hand.query_points(ctx.hand.forward(opt.params[None].to(ctx.hand.dtype)))[0]
        d = torch.cdist(q.float(), torch.as_tensor(feats.points[wanted], dtype=torch.float32)).min(dim=1).values
    return float(d.mean())


# -- runs of many trials --------------------------------------------------------------


def existing_records(out: Path, row: Row, method: str, seeds) -> dict[int, Path]:
    return {s: record_path(out, row.name, method, s) for s in seeds if record_path(out, row.name, method, s).is_file()}


def check_resume(out: Path, row: Row, method: str, seeds, resume: bool, cfg: BenchConfig) -> list[int]:
    """Seeds still to run. Existing records need ``resume`` and the same config; nothing is overwritten."""
    done = existing_records(out, row, method, seeds)
    if done and not resume:
        raise NafBenchError(f"{len(done)} trial records of {row.name!r} / {method} already exist under {out}: "
                            "pass --resume to finish the run, or --out to write elsewhere (nothing was overwritten)")
    want = config_hash(cfg)
    for seed, path in done.items():
        rec = read_record(path)
        if rec.get("config_hash") != want:
            raise NafBenchError(f"record {path} was made with other settings (config {rec.get('config_hash')}, now {want}): "
                                "resume with the same --set options, or use another --out")
    return [s for s in seeds if s not in done]


_WORKER: dict = {}


def _worker_init(row: Row, method: str, cfg: BenchConfig, device: str) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    _WORKER["ctx"] = prepare_row(row, method, cfg, device)


def _worker_trial(args) -> tuple[int, dict]:
    seed, out, record_dir = args
    ctx = _WORKER["ctx"]
    mcap = Path(record_dir) / f"seed_{seed:03d}.mcap" if record_dir else None
    rec = run_trial(ctx, seed, mcap)
    write_record(record_path(Path(out), ctx.row.name, ctx.method.name, seed), rec)
    return seed, rec


def run_row(row: Row, method: str, seeds, cfg: BenchConfig, out: Path, resume: bool = False, workers: int = 1,
            device: str = "cpu", record_dir: Path | None = None, log: Callable[[str], None] = print,
            progress: bool = True) -> list[dict]:
    """Run (or finish) the trials of ``row`` with ``method`` for ``seeds``; every record, old and new, by seed."""
    from tqdm import tqdm

    todo = check_resume(out, row, method, seeds, resume, cfg)
    done = {s: read_record(p) for s, p in existing_records(out, row, method, seeds).items()}
    if done:
        log(f"resuming: {len(done)} of {len(seeds)} trials already recorded")
    if todo:
        # prepare once here: pre-training fills the disk cache, so parallel workers only load it
        ctx = prepare_row(row, method, cfg, device, log)
        bar = tqdm(total=len(todo), desc=f"{method} {row.name}", unit="trial", disable=not progress, leave=False)

        def report(seed: int, rec: dict) -> None:
            done[seed] = rec
            bar.update(1)
            t = rec["timings_s"]
            total = sum(v for k, v in t.items() if isinstance(v, float))
            tqdm.write(f"  seed {seed}: {rec['outcome']:<12} rise {_fmt(rec['measures'].get('height_gain_m'))} m, "
                       f"{total:.1f} s  {rec['reason']}")

        if workers <= 1:
            for seed in todo:
                mcap = Path(record_dir) / f"seed_{seed:03d}.mcap" if record_dir else None
                rec = run_trial(ctx, seed, mcap)
                write_record(record_path(out, row.name, method, seed), rec)
                report(seed, rec)
        else:
            import multiprocessing

            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                     initializer=_worker_init, initargs=(row, method, cfg, device)) as pool:
                for seed, rec in pool.map(_worker_trial, [(s, str(out), str(record_dir) if record_dir else "") for s in todo]):
                    report(seed, rec)
        bar.close()
    return [done[s] for s in seeds]


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:+.3f}"


def summarise(records: list[dict]) -> str:
    """``"NAF: 7/10 [0.40, 0.89] success; outcomes: success 7, dropped 3"``."""
    from collections import Counter

    from naf_bench.eval.metrics import format_rate

    n = len(records)
    k = sum(1 for r in records if r.get("success"))
    outcomes = Counter(r.get("outcome") for r in records)
    return f"{format_rate(k, n)} success; outcomes: " + ", ".join(f"{o} {c}" for o, c in outcomes.most_common())

