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
from naf_bench.eval.demos import load_demo
from naf_bench.eval.experiments import Row, SceneRef, load_experiments
from naf_bench.eval.records import load_records, read_record, record_path, write_record
from naf_bench.eval.tables import write_ablation
from naf_bench.eval.trials import config_hash, prepare_row, run_trial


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


def run_ablation(cfg: BenchConfig, out: Path, trials: int | None = None, counts=None, device: str = "cpu",
                 log: Callable[[str], None] = print) -> list[Path]:
    """Run (or reuse) every ablation setting and write its table and figure; the paths written."""
    from tqdm import tqdm

    ab = load_experiments().ablation
    seeds = list(ab.seeds[:trials]) if trials else list(ab.seeds)
    root = Path(out) / "ablation"
    want = config_hash(cfg)
    for row, k, with_demo in ablation_rows(counts, seeds):
        todo = [s for s in seeds if not record_path(root, row.name, "naf", s).is_file()]
        for s in seeds:
            p = record_path(root, row.name, "naf", s)
            if p.is_file() and read_record(p).get("config_hash") != want:
                todo.append(s)  # made with other settings: rerun and replace
        if not todo:
            continue
        log(f"{row.name}: pre-training on {', '.join(map(str, row.pretrain))}")
        ctx = prepare_row(row, "naf", cfg, device, log)
        for seed in tqdm(sorted(set(todo)), desc=row.name, unit="scene", leave=False):
            rec = run_trial(ctx, seed, lift=False)
            rec["ablation"] = {"scenes": k, "with_demo_scene": with_demo}
            write_record(record_path(root, row.name, "naf", seed), rec)
    return write_ablation(Path(out), load_records(root))
