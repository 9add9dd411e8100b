"""The pre-training ablation (paper Fig. 6): NAF with 1..N monkey scenes, with and without the demo's own scene.

Evaluation is virtual, as in the paper: the hand is optimised in the same
evaluation scenes for every setting and scored by the mean distance from its
query points to the demo's target part (the monkey's right arm) in the test
cloud; no lift test runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from naf_bench.config import BenchConfig
from naf_bench.eval import stages
from naf_bench.eval.demos import load_demo
from naf_bench.eval.experiments import Row, SceneRef, load_experiments
from naf_bench.eval.records import (
    AblationSetting,
    TrialRecord,
    load_records,
)
from naf_bench.eval.stages import RowContext
from naf_bench.eval.tables import write_ablation


def ablation_rows(counts=None, seeds=None) -> list[tuple[Row, int, bool]]:
    """One pseudo-row per (scene count, demo scene included)."""
    ab = load_experiments().ablation
    demo = load_demo(ab.demo)
    demo_ref = SceneRef(demo.task, demo.seed)
    pool = [r for r in ab.pretrain_pool if r != demo_ref]
    out = []
    for k in counts or ab.scene_counts:
        for with_demo in (False, True):
            scenes = ([demo_ref] + pool[: k - 1]) if with_demo else pool[:k]
            name = f"ablation/{k}-scenes-{'with' if with_demo else 'without'}-demo"
            out.append((Row(name, "scene", tuple(scenes), ab.demo, ab.evaluate, tuple(seeds or ab.seeds), {}), k, with_demo))
    return out


def ablation_trial(ctx: RowContext, seed: int, setting: AblationSetting) -> TrialRecord:
    """One lift-free evaluation: sense, features, field, transfer, then the distance (m) from the hand's query
    points to the demo's target part in the test cloud."""
    return stages.lift_free(ctx, seed).record(ctx, ablation=setting)


def _ablation_job(ctx: RowContext, seed: int, mcap_path, setting: AblationSetting) -> TrialRecord:
    """:func:`ablation_trial` as a sweep's trial (no recording: nothing is executed)."""
    return ablation_trial(ctx, seed, setting)


def run_ablation(cfg: BenchConfig, out: Path, trials: int | None = None, counts=None, device: str = "cpu",
                 log: Callable[[str], None] = print, workers: int = 1, threads: int = 1, executor: str = "local",
                 ray_address: str | None = None) -> list[Path]:
    """Run (or reuse) every ablation setting and write its table and figure; the paths written.

    Existing records are reused only if made with the same settings and input files; others are refused (an
    error naming the record), never replaced. ``workers`` > 1 runs the evaluations on that many processes
    (the tables' sweep scheduler: each setting's pre-training once per process, none idle at the end), or Ray
    actors with ``executor="ray"`` (:func:`naf_bench.eval.runs.run_sweep`).
    """
    import functools

    from naf_bench.eval.runs import SweepGroup, run_sweep

    ab = load_experiments().ablation
    seeds = list(ab.seeds[:trials]) if trials else list(ab.seeds)
    root = Path(out) / "ablation"
    groups = [SweepGroup(row, "naf", tuple(seeds), functools.partial(_ablation_job, setting=AblationSetting(k, with_demo)))
              for row, k, with_demo in ablation_rows(counts, seeds)]
    # the sweep's wall time goes to OUT/ablation/sweeps/, as the tables' does to OUT/sweeps/
    run_sweep(groups, cfg, root, resume=True, workers=workers, threads=threads, device=device, log=log,
              executor=executor, ray_address=ray_address, sweep_log=root / "sweeps")
    return write_ablation(Path(out), load_records(root))
