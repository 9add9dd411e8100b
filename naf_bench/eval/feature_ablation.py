"""The feature-quality ablation (issue 14): which flaw of the 2D features each method survives.

Each flaw of the ``synthetic`` backbone (:class:`naf_bench.features.config.SyntheticBackboneConfig`) is swept
alone, in multiples of its default (0 = off, 1 = the default, 2 = twice it; clipped to the setting's range), the
other flaws at their defaults, for every method on a fixed set of table rows and seeds (``[feature_ablation]`` in
``experiments/paper.toml``). As in the pre-training ablation (:mod:`naf_bench.eval.ablation`, paper Fig. 6) the
metric is lift-free: sense, features, field, transfer, then the mean distance (m) from the hand's query points to
the demo's target part in the test cloud. At ``lift_levels`` the full trial with the lift test runs as well
(:func:`naf_bench.eval.trials.run_trial`).

A method that pre-trains (NAF, SparseDFF) pre-trains again at each level, on the row's pre-training scenes with
that level's features: the pre-training cache is keyed by the scenes' fused features (``fields/base.py``), so each
level gets its own weights and a rerun loads them. Cells whose settings coincide (every flaw's level 1 is the
default setting) share one set of records.

Records (one JSON a trial, :mod:`naf_bench.eval.records`) go to ``OUT/feature_ablation/records/<cell>/<method>/``,
each with a ``feature_ablation`` entry naming its flaw, level and flaw values; a rerun with the same settings skips
what is done, and refuses (naming the record) records made with other settings. The table, figure and summary
paragraph (:func:`write_feature_ablation`) are rebuilt from the records alone.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import defaultdict
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval import stages
from naf_bench.eval.experiments import Row
from naf_bench.eval.records import (
    TrialRecord,
    check_same_settings,
    load_records,
    record_path,
    row_config_hash,
    write_record,
)
from naf_bench.eval.stages import RowContext

FLAW_RANGES: dict[str, tuple[float, float]] = {
    "symmetric_confusion": (0.0, 1.0),
    "drift": (0.0, 1.0),
    "view_noise": (0.0, math.inf),
    "view_shift": (0.0, math.inf),
    "distractor_aliasing": (0.0, 1.0),
    "boundary_bleed": (0.0, 2.0),
}
"""The swept flaws of ``features.synthetic`` and the range the backbone accepts for each (its own checks)."""

FOLDER = "feature_ablation"
"""Subfolder of the results folder holding the records, the table and the figure."""


@dataclass(frozen=True)
class Cell:
    """One setting of the sweep on one table row: ``flaw`` at ``level`` times its default (``flaw`` None: every flaw
    at its default), evaluated lift-free or with the lift test."""

    row: Row
    flaw: str | None
    level: float
    """Multiple of the flaw's default (dimensionless)."""
    value: float | None
    """The flaw setting this gives, after clipping to its range (None for the default cell)."""
    lift: bool
    clipped: bool = False
    """Whether ``level`` times the default lay outside the flaw's range (``value`` is the range's end)."""

    @property
    def name(self) -> str:
        """The cell's pseudo-row name (its records' ``row``; the folder is its slug)."""
        setting = "default" if self.flaw is None else f"{self.flaw}={self.value:g}"
        return f"{'lift' if self.lift else 'virtual'}/{setting}/{self.row.name}"

    def pseudo_row(self, seeds: Iterable[int]) -> Row:
        """The row the trials run as: the table row's scenes and demo under the cell's name."""
        return dataclasses.replace(self.row, name=self.name, seeds=tuple(seeds), paper={})


def flaw_value(cfg: BenchConfig, flaw: str, level: float) -> float:
    """``level`` times the flaw's setting in ``cfg`` (its default unless overridden), clipped to the flaw's range."""
    if flaw not in FLAW_RANGES:
        raise NafBenchError(f"unknown flaw {flaw!r}; allowed: {', '.join(FLAW_RANGES)}")
    if level < 0:
        raise NafBenchError(f"flaw level {level} is negative (levels are multiples of the default, 0 = off)")
    lo, hi = FLAW_RANGES[flaw]
    return float(min(max(level * getattr(cfg.features.synthetic, flaw), lo), hi))


def level_config(cfg: BenchConfig, flaw: str | None, value: float | None) -> BenchConfig:
    """``cfg`` with ``features.synthetic.<flaw>`` set to ``value`` (``flaw`` None: ``cfg`` unchanged)."""
    if flaw is None:
        return cfg
    synthetic = dataclasses.replace(cfg.features.synthetic, **{flaw: float(value)})
    return dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, synthetic=synthetic))


def plan_cells(cfg: BenchConfig, rows: Iterable[Row], flaws: Iterable[str], levels: Iterable[float],
               lift_levels: Iterable[float] = ()) -> list[Cell]:
    """Every distinct cell: lift-free ones for ``levels``, then lift-tested ones for ``lift_levels``, per row and
    flaw. A level whose clipped setting equals ``cfg``'s own is the shared default cell; levels that clip to one
    setting are one cell."""
    if cfg.features.backbone != "synthetic":
        raise NafBenchError(f"the feature ablation sweeps the synthetic backbone's flaws; features.backbone is "
                            f"{cfg.features.backbone!r}")
    flaws, rows = list(flaws), list(rows)
    for flaw in flaws:
        if flaw not in FLAW_RANGES:
            raise NafBenchError(f"unknown flaw {flaw!r}; allowed: {', '.join(FLAW_RANGES)}")
        if getattr(cfg.features.synthetic, flaw) == 0:
            raise NafBenchError(f"features.synthetic.{flaw} is 0: multiples of it are all 0, nothing to sweep")
    cells, seen = [], set()
    for lift, chosen in ((False, list(levels)), (True, list(lift_levels))):
        for row in rows:
            for flaw in flaws:
                for level in chosen:
                    value = flaw_value(cfg, flaw, level)
                    if value == getattr(cfg.features.synthetic, flaw):
                        cell = Cell(row, None, 1.0, None, lift)
                    else:
                        clipped = value != level * getattr(cfg.features.synthetic, flaw)
                        cell = Cell(row, flaw, float(level), value, lift, clipped)
                    if cell.name not in seen:
                        seen.add(cell.name)
                        cells.append(cell)
    return cells


def flaw_values(cfg: BenchConfig) -> dict[str, float]:
    """Every swept flaw's setting in ``cfg``."""
    return {f: float(getattr(cfg.features.synthetic, f)) for f in FLAW_RANGES}


def virtual_trial(ctx: RowContext, seed: int) -> TrialRecord:
    """One lift-free evaluation (as the pre-training ablation's): sense, features, field, transfer, then the mean
    distance (m) from the hand's query points to the demo's target part in the test cloud."""
    return stages.lift_free(ctx, seed).record(ctx)


def paired_trial(ctx: RowContext, lift_ctx: RowContext, seed: int) -> tuple[TrialRecord, TrialRecord]:
    """The lift-free evaluation (record of ``ctx``) and the full trial with the lift test (record of ``lift_ctx``,
    the same as :func:`naf_bench.eval.trials.run_trial` gives) from one optimisation: the lift trial's transfer
    is the lift-free one's (same scene, field and generator), so it is not run twice."""
    run = stages.lift_free(ctx, seed)
    selected = stages.select(run.transferred, run.sensed, lift_ctx)
    lift_distance = stages.target_part_distance(lift_ctx.hand, lift_ctx.demo.target_parts, run.featured, selected.result)
    lifted = stages.lift(selected, run.sensed)
    return run.record(ctx), stages.record(lift_ctx, run.featured, run.scene_field, run.transferred, lift_distance,
                                          selected, lifted)


def cell_record(cell: Cell, record: TrialRecord) -> dict:
    """The stored form of a trial of ``cell``: the trial record plus its ``feature_ablation`` entry."""
    out = record.to_dict()
    out["feature_ablation"] = {"row": cell.row.name, "flaw": cell.flaw, "level": cell.level, "value": cell.value,
                               "lift": cell.lift, "clipped": cell.clipped, "flaws": flaw_values(record.config)}
    return out


@dataclass
class Job:
    """The missing trials of one (row, flaw setting, method): its lift-free and lift-tested cells share one
    preparation (pre-training) and, seed by seed, one optimisation."""

    cfg: BenchConfig
    method: str
    cells: dict = dataclasses.field(default_factory=dict)
    """lift (bool) -> the Cell."""
    missing: dict = dataclasses.field(default_factory=dict)
    """lift (bool) -> seeds without a record."""


def run_feature_ablation(cfg: BenchConfig, out: Path, rows: Iterable[Row] | None = None,
                         methods: Iterable[str] | None = None, seeds: Iterable[int] | None = None,
                         flaws: Iterable[str] | None = None, levels: Iterable[float] | None = None,
                         lift_levels: Iterable[float] | None = None, lift: bool = True, trials: int | None = None,
                         device: str = "cpu", progress: bool = True, log: Callable[[str], None] = print) -> list[Path]:
    """Run (or finish) the sweep and write its table and figure; the paths written.

    Every argument left None comes from ``[feature_ablation]`` of the experiments file; ``rows`` may be given as
    :class:`Row` objects (a test's own row). ``lift`` False skips the lift-tested cells; ``trials`` keeps the first
    that many seeds. Lift-free and lift-tested cells of one setting share each seed's optimisation. Existing records are
    reused only if made with the same settings and input files; any other is refused (an error naming it) before
    anything runs, never replaced.
    """
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.methods import METHODS

    spec = load_experiments().feature_ablation
    if spec is None and None in (rows, methods, seeds, flaws, levels):
        raise NafBenchError("the experiments file has no [feature_ablation] section; pass rows, methods, seeds, flaws "
                            "and levels")
    if rows is None:
        rows = [load_experiments().row(name) for name in spec.rows]
    rows = list(rows)
    methods = list(methods if methods is not None else spec.methods)
    seeds = [int(s) for s in (seeds if seeds is not None else spec.seeds)]
    if trials is not None:
        if trials < 1:
            raise NafBenchError(f"--trials must be at least 1, got {trials}")
        seeds = seeds[:trials]
    flaws = list(flaws if flaws is not None else spec.flaws)
    levels = list(levels if levels is not None else spec.levels)
    lift_levels = list(lift_levels if lift_levels is not None else (spec.lift_levels if spec is not None else ()))
    for m in methods:
        METHODS.get(m)  # unknown names list the registered ones
    if not (rows and methods and seeds and flaws and levels):
        raise NafBenchError("the feature ablation needs at least one row, method, seed, flaw and level")
    cells = plan_cells(cfg, rows, flaws, levels, lift_levels if lift else ())
    root = Path(out) / FOLDER

    jobs: dict[tuple, Job] = {}
    for cell in cells:  # every existing record is checked before anything runs
        cell_cfg = level_config(cfg, cell.flaw, cell.value)
        want = row_config_hash(cell_cfg, cell.pseudo_row(seeds))
        for method in methods:
            paths = {s: record_path(root, cell.name, method, s) for s in seeds}
            check_same_settings([p for p in paths.values() if p.is_file()], want)
            job = jobs.setdefault((cell.row.name, cell.flaw, cell.value, method), Job(cell_cfg, method))
            job.cells[cell.lift] = cell
            job.missing[cell.lift] = [s for s, p in paths.items() if not p.is_file()]
    missing = sum(len(v) for job in jobs.values() for v in job.missing.values())
    log(f"feature ablation: {len(cells)} cells x {len(methods)} methods x {len(seeds)} seeds; "
        f"{len(cells) * len(methods) * len(seeds) - missing} trials recorded, {missing} to run")
    started, status, t0 = datetime.now(timezone.utc), "interrupted", time.perf_counter()
    try:
        run_jobs([j for j in jobs.values() if any(j.missing.values())], seeds, root, device, progress, log)
        status = "complete"
    finally:
        if missing:  # the run's wall time, as the tables' sweeps keep theirs (OUT/feature_ablation/sweeps/)
            write_wall_time(root / "sweeps", started, time.perf_counter() - t0, status, missing,
                            {"rows": [r.name for r in rows], "methods": methods, "flaws": flaws, "seeds": seeds})
    return write_feature_ablation(Path(out), load_records(root))


def write_wall_time(folder: Path, started: datetime, wall_s: float, status: str, trials: int, what: dict) -> Path:
    """``folder/run_<UTC start>.json``: how long one ``ablate-features`` process took for the trials it ran (wall s,
    measured by itself), what it ran, and the versions; the path written."""
    from naf_bench.eval.records import software_versions
    from naf_bench.io import ensure_writable_dir, write_stamped_json

    return write_stamped_json(ensure_writable_dir(Path(folder)), "run", started,
                              {"status": status, "started_utc": started.isoformat(timespec="seconds"),
                               "finished_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                               "wall_s": round(wall_s, 3), "trials_planned": trials, **what,
                               "versions": software_versions()})


def run_jobs(jobs: list[Job], seeds, root: Path, device: str, progress: bool, log: Callable[[str], None]) -> None:
    """Run the missing trials of each job, writing each record as soon as it is made."""
    from naf_bench.eval.trials import prepare_row

    for job in jobs:
        first = job.cells.get(False) or job.cells[True]
        ctx = prepare_row(first.pseudo_row(seeds), job.method, job.cfg, device, log)
        contexts = {lift: dataclasses.replace(ctx, row=cell.pseudo_row(seeds)) for lift, cell in job.cells.items()}
        todo = sorted(set(job.missing.get(False, [])) | set(job.missing.get(True, [])))
        if progress:
            from tqdm import tqdm

            todo = tqdm(todo, desc=f"{job.method} {first.name}", unit="trial", leave=False)
        for seed in todo:
            made = {}
            if seed in job.missing.get(True, []):
                made[False], made[True] = paired_trial(contexts.get(False, contexts[True]), contexts[True], seed)
            else:
                made[False] = virtual_trial(contexts[False], seed)
            for lift in (False, True):
                if seed in job.missing.get(lift, []):
                    write_record(record_path(root, job.cells[lift].name, job.method, seed),
                                 cell_record(job.cells[lift], made[lift]))


# -- the table, the figure and the paragraph, from records alone ----------------------------------------


@dataclass
class Summary:
    """The records of one (table row, flaw, level, method), lift-free distances (m) and lift outcomes."""

    distances_m: list[float] = dataclasses.field(default_factory=list)
    seeds: list[int] = dataclasses.field(default_factory=list)
    """The seed of each distance, in the same order."""
    lifts: list[bool] = dataclasses.field(default_factory=list)
    value: float | None = None
    """The flaw's setting (after clipping)."""
    clipped: bool = False
    """Whether the level's multiple of the default was clipped to the flaw's range."""


def summarise(records: list[dict]) -> tuple[list[str], list[str], list[str], dict]:
    """(table rows, flaws, methods, {(row, flaw, level, method): Summary}) of feature-ablation records; the default
    cell's records count as level 1 of every flaw seen."""
    from naf_bench.eval.tables import METHOD_ORDER

    mine = [r for r in records if r.get("feature_ablation")]
    rows = list(dict.fromkeys(r["feature_ablation"]["row"] for r in mine))
    flaws = [f for f in FLAW_RANGES if any(r["feature_ablation"]["flaw"] == f for r in mine)]
    seen = {r["method"] for r in mine}
    methods = [m for m in METHOD_ORDER if m in seen] + sorted(seen - set(METHOD_ORDER))
    out: dict[tuple, Summary] = defaultdict(Summary)
    for r in mine:
        fa = r["feature_ablation"]
        targets = [(f, 1.0) for f in flaws] if fa["flaw"] is None else [(fa["flaw"], float(fa["level"]))]
        for flaw, level in targets:
            s = out[(fa["row"], flaw, level, r["method"])]
            s.value = fa["flaws"][flaw]
            s.clipped = s.clipped or bool(fa.get("clipped", False) and fa["flaw"] == flaw)
            if fa["lift"]:
                s.lifts.append(bool(r.get("success")))
            elif r.get("query_to_target_part_m") is not None:
                s.distances_m.append(float(r["query_to_target_part_m"]))
                s.seeds.append(int(r["seed"]))
    return rows, flaws, methods, dict(out)


def _levels(summary: dict, row: str, flaw: str) -> list[float]:
    return sorted({k[2] for k in summary if k[0] == row and k[1] == flaw})


def _distance_cell(s: Summary | None) -> str:
    if s is None or not s.distances_m:
        return "not run"
    v = 100 * np.asarray(s.distances_m)
    return f"{v.mean():.1f} ± {v.std():.1f} (n={len(v)})"


def _lift_cell(s: Summary | None) -> str:
    if s is None or not s.lifts:
        return ""
    return f"{sum(s.lifts)}/{len(s.lifts)}"


def degradation(summary: dict, rows: list[str], flaw: str, method: str) -> tuple[float, float, int] | None:
    """How much ``method``'s distance grows (cm) from the flaw off (level 0) to its highest level run: the change of
    the seed mean, averaged over ``rows``, its standard error (cm) and the highest level; None without both ends."""
    deltas, variances, top = [], [], None
    for row in rows:
        levels = [lv for lv in _levels(summary, row, flaw) if summary.get((row, flaw, lv, method)) is not None
                  and summary[(row, flaw, lv, method)].distances_m]
        if 0.0 not in levels or len(levels) < 2:
            continue
        lo = 100 * np.asarray(summary[(row, flaw, 0.0, method)].distances_m)
        hi = 100 * np.asarray(summary[(row, flaw, levels[-1], method)].distances_m)
        deltas.append(hi.mean() - lo.mean())
        variances.append(lo.var(ddof=1) / len(lo) + hi.var(ddof=1) / len(hi) if min(len(lo), len(hi)) > 1 else np.nan)
        top = levels[-1] if top is None else min(top, levels[-1])
    if not deltas:
        return None
    return float(np.mean(deltas)), float(np.sqrt(np.sum(variances)) / len(variances)), top


def peak_level(summary: dict, rows: list[str], flaw: str, method: str) -> float | None:
    """The level at which ``method``'s seed-mean distance, averaged over the rows that have it, is largest."""
    means = defaultdict(list)
    for row in rows:
        for lv in _levels(summary, row, flaw):
            s = summary.get((row, flaw, lv, method))
            if s is not None and s.distances_m:
                means[lv].append(float(np.mean(s.distances_m)))
    return max(means, key=lambda lv: np.mean(means[lv])) if means else None


def findings(summary: dict, rows: list[str], flaws: list[str], methods: list[str]) -> str:
    """A paragraph, computed from the numbers, saying which method degrades fastest under which flaw."""
    from naf_bench.eval.tables import METHOD_LABEL

    def label(m: str) -> str:
        return METHOD_LABEL.get(m, m)

    def se_text(se: float) -> str:
        return "" if not np.isfinite(se) else f" ± {se:.1f}"

    sentences, worst_by_method = [], defaultdict(list)
    for flaw in flaws:
        found = {m: d for m in methods if (d := degradation(summary, rows, flaw, m)) is not None}
        if not found:
            continue
        for m, (delta, se, top) in found.items():
            worst_by_method[m].append((delta, flaw, top))
        order = sorted(found, key=lambda m: -found[m][0])
        first = order[0]
        delta, se, top = found[first]
        others = ", ".join(f"{label(m)} {found[m][0]:+.1f}{se_text(found[m][1])}" for m in order[1:])
        if delta <= 0 or (np.isfinite(se) and delta <= se):
            why = "degrades" if delta <= 0 else "degrades by more than its seeds' standard error"
            text = (f"Under `{flaw}` no method {why} from none to x{top:g} its default (largest change "
                    f"{label(first)} {delta:+.1f}{se_text(se)} cm{'; ' + others if others else ''}).")
        else:
            text = (f"Under `{flaw}`, {label(first)} degrades fastest: its distance changes by {delta:+.1f}{se_text(se)} cm "
                    f"from none to x{top:g} its default{' (' + others + ' cm)' if others else ''}.")
            if len(order) > 1:
                d2, se2, _ = found[order[1]]
                gap_se = math.hypot(se, se2)
                if not np.isfinite(gap_se) or delta - d2 <= gap_se:
                    text += f" That is not separable from {label(order[1])} at these seeds (gap {delta - d2:.1f} cm"
                    text += f", standard error {gap_se:.1f} cm)." if np.isfinite(gap_se) else ", one seed)."
            peak = peak_level(summary, rows, flaw, first)
            if peak is not None and peak != top:  # a spread of outcomes, not a steady decline
                text += (f" {label(first)}'s distance is largest at x{peak:g}, not at x{top:g}: it does not grow "
                         f"steadily with the flaw.")
        sentences.append(text)
    for m in methods:
        if worst_by_method.get(m):
            delta, flaw, top = max(worst_by_method[m])
            if delta > 0:
                sentences.append(f"{label(m)} is hurt most by `{flaw}` ({delta:+.1f} cm from none to x{top:g}).")
            else:
                sentences.append(f"No flaw makes {label(m)}'s distance grow (largest change {delta:+.1f} cm, `{flaw}`).")
    if not sentences:
        return "No flaw has records at level 0 and a higher level yet, so nothing can be said about degradation."
    scope = (f"Changes are of the mean query-to-part distance over the seeds, averaged over {len(rows)} row"
             f"{'s' if len(rows) != 1 else ''}; ± is the standard error from the seeds. ")
    return scope + " ".join(sentences)


MOVE_CM = 1.0
"""A seed-mean distance that changes by more than this between a flaw's levels (cm) counts as moved by it."""

SPLIT_CM = 10.0
"""Seeds of one cell whose distances lie further apart than this (cm) have split: some found the part, some not."""


def _cm(s: Summary) -> np.ndarray:
    return 100 * np.asarray(s.distances_m)


def seed_facts(summary: dict, rows: list[str], flaws: list[str], methods: list[str]) -> list[str]:
    """Bullets, computed from the numbers, on what the means hide: which flaws move which method on each row, where a
    method's seeds split, flaws that change nothing, and the lift test's best cell."""
    from naf_bench.eval.tables import METHOD_LABEL

    def label(m: str) -> str:
        return METHOD_LABEL.get(m, m)

    def cells(row: str, m: str):
        for flaw in flaws:
            for lv in _levels(summary, row, flaw):
                c = summary.get((row, flaw, lv, m))
                if c is not None and c.distances_m:
                    yield flaw, lv, c

    def setting(flaw: str, level: float) -> tuple:
        return ("default",) if level == 1.0 else (flaw, level)  # the default cell is level x1 of every flaw

    bullets = []
    for row in rows:
        moved = []
        for m in methods:
            spreads = []
            for flaw in flaws:
                means = [_cm(c).mean() for f, _, c in cells(row, m) if f == flaw]
                if len(means) > 1 and max(means) - min(means) > MOVE_CM:
                    spreads.append((max(means) - min(means), flaw))
            if spreads:
                moved.append(f"{label(m)} under " + ", ".join(f"`{f}` ({d:.1f} cm)" for d, f in sorted(spreads, reverse=True)))
        if moved:
            bullets.append(f"On `{row}`, a flaw's levels move the mean distance by more than {MOVE_CM:g} cm for "
                           + "; ".join(moved) + " (largest minus smallest mean over the levels).")
        else:
            bullets.append(f"On `{row}`, no flaw's levels move any method's mean distance by more than {MOVE_CM:g} cm.")
        for m in methods:
            mine = list(cells(row, m))
            split = [(f, lv, c) for f, lv, c in mine if np.ptp(_cm(c)) > SPLIT_CM]
            if not split:
                continue
            best = min(mine, key=lambda fc: _cm(fc[2]).mean())
            default = next((c for f, lv, c in mine if lv == 1.0), None)
            by_seed = [] if default is None else sorted(zip(default.seeds, _cm(default)))
            at_default = ("" if default is None else "; with every flaw at its default, seeds "
                          + ", ".join(str(sd) for sd, _ in by_seed) + " end "
                          + ", ".join(f"{v:.1f}" for _, v in by_seed) + " cm from the part")
            bullets.append(f"{label(m)}'s seeds split on `{row}`: in {len({setting(f, lv) for f, lv, _ in split})} of "
                           f"{len({setting(f, lv) for f, lv, _ in mine})} settings they end more than {SPLIT_CM:g} cm apart"
                           f"{at_default}. Its lowest mean there is `{best[0]}` at x{best[1]:g} "
                           f"({_cm(best[2]).mean():.1f} cm, seeds {_cm(best[2]).min():.1f}-{_cm(best[2]).max():.1f} cm).")
        for flaw in flaws:
            per_level = defaultdict(dict)
            for m in methods:
                for f, lv, c in cells(row, m):
                    if f == flaw:
                        per_level[lv][m] = sorted(zip(c.seeds, c.distances_m))
            if len(per_level) > 1 and all(v == next(iter(per_level.values())) for v in per_level.values()):
                bullets.append(f"`{flaw}` leaves every distance of `{row}` the same at all {len(per_level)} levels.")
    lifts = [(sum(c.lifts), len(c.lifts)) for c in summary.values() if c.lifts]
    if lifts:
        most = max(lifts)
        bullets.append(f"The lift test succeeds in at most {most[0]} of {most[1]} trials in any cell.")
    return bullets


def markdown(records: list[dict]) -> str:
    """The table (one per table row: flaw x level by method) and the generated paragraph, as Markdown."""
    from naf_bench.eval.tables import METHOD_LABEL, provenance

    rows, flaws, methods, summary = summarise(records)
    lifted = any(s.lifts for s in summary.values())
    lines = ["# Feature-quality ablation: which flaw of the 2D features each method survives (issue 14)", "",
             ("Each flaw of the `synthetic` backbone swept alone, in multiples of its default (x0 = off, x1 = the "
              "default; clipped to the setting's range), the other flaws at their defaults. Cells: mean ± standard "
              "deviation over seeds of the distance (cm) from the optimised hand's query points to the demo's target "
              "part in the test cloud (lift-free, as the paper's Fig. 6; lower is better)"
              + ("; `lifted`: successes of full trials with the lift test, where run." if lifted else ".")), ""]
    if not rows:
        lines.append("No records yet.")
    header = ["flaw", "level", "setting"]
    for m in methods:
        header.append(f"{METHOD_LABEL.get(m, m)} (cm)")
        if lifted:
            header.append(f"{METHOD_LABEL.get(m, m)} lifted")
    for row in rows:
        lines += [f"## {row}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for flaw in flaws:
            for level in _levels(summary, row, flaw):
                got = [summary.get((row, flaw, level, m)) for m in methods]
                value = next((s.value for s in got if s is not None), None)
                clipped = any(s is not None and s.clipped for s in got)
                cells = [f"`{flaw}`", f"x{level:g}" + (" (default)" if level == 1.0 else ""),
                         "" if value is None else f"{value:g}" + (" (clipped)" if clipped else "")]
                for s in got:
                    cells.append(_distance_cell(s))
                    if lifted:
                        cells.append(_lift_cell(s) or "-")
                lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## What it shows (generated from the numbers above)", "", findings(summary, rows, flaws, methods), ""]
    facts = seed_facts(summary, rows, flaws, methods)
    if facts:
        lines += ["## What the seeds add (generated from the records)", "", *[f"- {b}" for b in facts], ""]
    lines += ["Produced by `naf-bench ablate-features` from `results/feature_ablation/records/`.", ""]
    mine = [r for r in records if r.get("feature_ablation")]
    if mine:  # one config hash a cell: count them rather than list them all
        lines += [f"- {p}" for p in provenance(mine) if not p.startswith("config hash")]
        lines.append(f"- config hashes: {len({r['config_hash'] for r in mine})} distinct (one per row and flaw setting)")
    return "\n".join(lines) + "\n"


def figure(records: list[dict]) -> bytes:
    """PNG: one panel per flaw, mean distance (cm) against the level, a line per method (line style per table row)."""
    from naf_bench.eval.tables import METHOD_LABEL
    from naf_bench.viz import figure_png_bytes, pyplot

    rows, flaws, methods, summary = summarise(records)
    colours = {"naf": "#4c72b0", "sparsedff": "#dd8452", "dff": "#55a868", "oracle": "#8172b2"}
    styles = ["-", "--", ":", "-."]
    plt = pyplot()
    ncols = min(3, max(1, len(flaws)))
    nrows = max(1, math.ceil(len(flaws) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 2.9 * nrows + 0.6), dpi=110, squeeze=False)
    for ax in axes.flat[len(flaws):]:
        ax.set_visible(False)
    for ax, flaw in zip(axes.flat, flaws):
        for i, row in enumerate(rows):
            for m in methods:
                pts = [(lv, summary[(row, flaw, lv, m)]) for lv in _levels(summary, row, flaw)
                       if (row, flaw, lv, m) in summary and summary[(row, flaw, lv, m)].distances_m]
                if not pts:
                    continue
                xs = [lv for lv, _ in pts]
                means = [100 * np.mean(s.distances_m) for _, s in pts]
                sds = [100 * np.std(s.distances_m) for _, s in pts]
                ax.errorbar(xs, means, yerr=sds, marker="o", ms=3, capsize=2, color=colours.get(m),
                            linestyle=styles[i % len(styles)], label=f"{METHOD_LABEL.get(m, m)}, {row}")
        ax.axvline(1.0, color="#999999", lw=0.8, ls=":")
        ax.set_title(flaw, fontsize=9)
        ax.set_xlabel("level (x default)", fontsize=8)
        ax.set_ylabel("query points to target part (cm)", fontsize=7)
        ax.tick_params(labelsize=7)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, fontsize=6, loc="lower center", ncol=min(3, len(handles)))
    fig.suptitle("Feature-quality ablation: one flaw at a time (naf-bench, simulated)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06 + 0.03 * math.ceil(len(handles) / 3), 1, 0.96))
    return figure_png_bytes(fig)


def write_feature_ablation(results: Path, records: list[dict]) -> list[Path]:
    """``results/feature_ablation/table.md`` and ``figure.png`` from feature-ablation records, then the regeneration's
    wall time and the READMEs' blocks; the paths written (table and figure first)."""
    from naf_bench.eval.readme_blocks import refresh_readmes
    from naf_bench.eval.regeneration import write_regeneration
    from naf_bench.io import atomic_write_bytes

    folder = Path(results) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    table, png = folder / "table.md", folder / "figure.png"
    atomic_write_bytes(table, markdown(records).encode())
    atomic_write_bytes(png, figure(records))
    return [table, png] + write_regeneration(results) + refresh_readmes(results)
