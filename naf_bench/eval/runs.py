"""Runs of many trials: resume without losing or repeating a trial, worker processes, plugins.

A run writes one record a trial under ``OUT/records/`` (:mod:`naf_bench.eval.records`);
records of other settings or input files (another :func:`naf_bench.eval.records.config_hash`)
are refused, never replaced.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Callable

import torch

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Row
from naf_bench.eval.records import (
    check_same_settings,
    read_record,
    record_path,
    row_config_hash,
    write_record,
)
from naf_bench.eval.trials import prepare_row, run_trial
from naf_bench.plugins import load_plugins


def existing_records(out: Path, row: Row, method: str, seeds) -> dict[int, Path]:
    """The records of ``seeds`` already under ``out``, by seed."""
    return {s: record_path(out, row.name, method, s) for s in seeds if record_path(out, row.name, method, s).is_file()}


def check_resume(out: Path, row: Row, method: str, seeds, resume: bool, cfg: BenchConfig) -> list[int]:
    """Seeds still to run. Existing records need ``resume`` and the same config hash; nothing is overwritten."""
    done = existing_records(out, row, method, seeds)
    if done and not resume:
        raise NafBenchError(f"{len(done)} trial records of {row.name!r} / {method} already exist under {out}: "
                            "pass --resume to finish the run, or --out to write elsewhere (nothing was overwritten)")
    check_same_settings(done.values(), row_config_hash(cfg, row))
    return [s for s in seeds if s not in done]


_WORKER_CONTEXT: dict = {}
"""The row context of this worker process (set once by its initializer)."""


def _worker_init(row: Row, method: str, cfg: BenchConfig, device: str, plugins: tuple[str, ...]) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)
    load_plugins(plugins)  # a spawned worker has none of the parent's imports: the plugins' methods first
    _WORKER_CONTEXT["ctx"] = prepare_row(row, method, cfg, device)


def _mcap_path(record_dir, seed: int) -> Path | None:
    return Path(record_dir) / f"seed_{seed:03d}.mcap" if record_dir else None


def _worker_trial(args) -> tuple[int, dict]:
    seed, out, record_dir = args
    ctx = _WORKER_CONTEXT["ctx"]
    rec = run_trial(ctx, seed, _mcap_path(record_dir, seed)).to_dict()
    write_record(record_path(Path(out), ctx.row.name, ctx.method.name, seed), rec)
    return seed, rec


def run_row(row: Row, method: str, seeds, cfg: BenchConfig, out: Path, resume: bool = False, workers: int = 1,
            device: str = "cpu", record_dir: Path | None = None, log: Callable[[str], None] = print,
            progress: bool = True, plugins: tuple[str, ...] = ()) -> list[dict]:
    """Run (or finish) the trials of ``row`` with ``method`` for ``seeds``; every record, old and new, by seed.

    ``plugins`` (module names) are imported here and in every worker process before the row is prepared.
    """
    from tqdm import tqdm

    plugins = tuple(plugins)
    load_plugins(plugins)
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
                rec = run_trial(ctx, seed, _mcap_path(record_dir, seed)).to_dict()
                write_record(record_path(out, row.name, method, seed), rec)
                report(seed, rec)
        else:
            import multiprocessing

            with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                     initializer=_worker_init, initargs=(row, method, cfg, device, plugins)) as pool:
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
