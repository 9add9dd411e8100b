"""The paper's success tables and the ablation, rebuilt from per-trial records alone.

``results/tables/<table>.md`` and ``.tex`` hold, for each row, each method's
successes out of its trials with a Wilson 95% interval, the paper's
real-robot count beside it (none for the oracle, which the paper does not
have), and the backbone, seeds and versions that produced the records;
``comparison.md`` (:mod:`naf_bench.eval.comparison`) sets each method
against its row's ceiling and the paper. Nothing here runs a trial.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from naf_bench.eval.comparison import PRODUCED_BY, comparison_markdown, count, rate_cell
from naf_bench.eval.experiments import TABLES, Experiments
from naf_bench.eval.findings import findings_markdown
from naf_bench.eval.paired import paired_markdown
from naf_bench.eval.readme_blocks import refresh_readmes
from naf_bench.eval.regeneration import write_regeneration
from naf_bench.eval.records import load_records
from naf_bench.io import atomic_write_bytes

METHOD_ORDER = ("naf", "sparsedff", "dff", "oracle")
METHOD_LABEL = {"naf": "NAF", "sparsedff": "SparseDFF", "dff": "DFF", "oracle": "Oracle (ceiling, ground truth)"}
"""The oracle (:mod:`naf_bench.methods.oracle`) sees the true object pose: each row's ceiling, with no paper number."""
CONTROL_LABEL = {"dff_sharp": "DFF sharpened (control)", "naf_idw_residual": "NAF, IDW residual (control)"}
"""The control methods (docs/naf.md): extra lines of the summary where they have records, not columns of the paper's
tables (the paper has no such column)."""


def paper_cell(row, method: str) -> str:
    """The paper's real-robot count of ``method`` on ``row`` ("k/10"), or "-" where the paper has none."""
    return f"{row.paper[method]}/10" if method in row.paper else "-"


def _with_paper(method: str) -> bool:
    """Whether the per-table files give ``method`` a paper column: every method but the oracle (the paper has none)."""
    return method != "oracle"


def _cell(records: list[dict]) -> tuple[int, int, str]:
    """(successes, trials, "k/n [Wilson 95%]" or "not run")."""
    k, n = count(records)
    return k, n, rate_cell((k, n))


def group_records(records: list[dict]) -> dict[tuple[str, str], list[dict]]:
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        if "outcome" in r:  # ablation records carry no lift outcome
            groups[(r["row"], r["method"])].append(r)
    return groups


def provenance(records: list[dict]) -> list[str]:
    """What produced the records: backbones, versions, commits, config hashes, seeds."""
    def values(key, sub=None):
        out = Counter()
        for r in records:
            v = r.get(key) if sub is None else r.get(key, {}).get(sub)
            out[str(v)] += 1
        return ", ".join(f"{k} ({c})" for k, c in sorted(out.items()))

    seeds = sorted({r["seed"] for r in records})
    return [
        f"trials: {len(records)}; seeds: {seeds[0] if seeds else '-'}..{seeds[-1] if seeds else '-'}",
        f"backbone: {values('backbone')}",
        f"naf-bench: {values('versions', 'naf_bench')}; git commit: {values('versions', 'git_commit')}",
        f"mujoco: {values('versions', 'mujoco')}; torch: {values('versions', 'torch')}",
        f"config hash: {values('config_hash')}",
    ]


def table_rows(experiments: Experiments, table: str, groups) -> list[dict]:
    rows = []
    for row in experiments.rows:
        if row.table != table:
            continue
        entry = {"row": row, "cells": {}}
        for m in METHOD_ORDER:
            entry["cells"][m] = _cell(groups.get((row.name, m), []))
        rows.append(entry)
    return rows


def markdown_table(experiments: Experiments, table: str, groups, records: list[dict]) -> str:
    lines = [f"# {table.capitalize()} table: simulated lift tests (ours) beside the paper's real robot",
             "",
             "Each cell: successes / trials [Wilson 95% interval] in naf-bench; *paper* = the paper's real-robot count out of 10.",
             "The oracle is each row's ceiling, not a method: it uses the ground-truth object pose (DESIGN.md section 4).",
             "",
             "| pre-train | demo | test | "
             + " | ".join(f"{METHOD_LABEL[m]} (ours)" + (f" | {METHOD_LABEL[m]} (paper)" if _with_paper(m) else "")
                          for m in METHOD_ORDER) + " |",
             "|---|---|---|" + "".join("---|---|" if _with_paper(m) else "---|" for m in METHOD_ORDER)]
    for entry in table_rows(experiments, table, groups):
        row = entry["row"]
        pre = ", ".join(str(r) for r in row.pretrain)
        cells = " | ".join(f"{entry['cells'][m][2]} | {paper_cell(row, m)}" if _with_paper(m) else entry["cells"][m][2]
                           for m in METHOD_ORDER)
        lines.append(f"| {pre} | {row.demo} | {row.test} | {cells} |")
    mine = [r for r in records if any(r["row"] == row.name for row in experiments.rows if row.table == table)]
    outcomes = Counter((r["method"], r["outcome"]) for r in mine)
    if outcomes:
        lines += ["", "Outcomes of every trial of this table:", ""]
        for m in METHOD_ORDER:
            parts = [f"{o} {c}" for (mm, o), c in sorted(outcomes.items()) if mm == m]
            if parts:
                lines.append(f"- {METHOD_LABEL[m]}: " + ", ".join(parts))
    lines += decomposition_lines(mine)
    lines += ["", PRODUCED_BY + ":", ""]
    lines += [f"- {p}" for p in provenance(mine)] if mine else ["- no records yet"]
    return "\n".join(lines) + "\n"


FAR_FROM_TARGET_M = 0.10
"""An executed hand whose query points lie farther than this from the target part (or object), on average, ran off (m)."""


def decomposition_lines(records: list[dict]) -> list[str]:
    """The failure decomposition of the records that carry the field-minimum diagnostic (``optim.field_minimum``;
    none: no lines): per (row, method), how often the method and the descent from the truth lift, and each failure
    of the method called the search's (the field minimum lifts) or the field's (it does not either)."""
    cells: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in records:
        if r.get("field_minimum") and "outcome" in r:
            cells[(r["row"], r["method"])].append(r)
    if not cells:
        return []
    lines = ["", "Where the failures come from (the same optimisation restarted from the true grasp, lift-tested; "
             "docs/transfer.md):", "",
             "| row | method | trials | method lifts | field minimum lifts | failures: search's | field's | "
             "executed energy within 2% of the minimum or below | executed palm from the truth, median | "
             "hands over 10 cm from the target part | from the target object |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    order = {m: k for k, m in enumerate(METHOD_ORDER)}
    for (row, method), cell in sorted(cells.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], len(order)), kv[0][1])):
        fm = [r["field_minimum"] for r in cell]
        search = sum(not r["success"] and f["success"] for r, f in zip(cell, fm))
        field = sum(not r["success"] and not f["success"] for r, f in zip(cell, fm))
        close = sum(f.get("energy_gap") is not None and f["energy_gap"] <= 0.02 for f in fm)
        off_m = [f["executed_from_truth_m"] for f in fm if f.get("executed_from_truth_m") is not None]
        off_deg = [f["executed_from_truth_deg"] for f in fm if f.get("executed_from_truth_deg") is not None]
        palm = f"{100 * float(np.median(off_m)):.1f} cm, {float(np.median(off_deg)):.0f} deg" if off_m and off_deg else "-"
        far = sum((r.get("query_to_target_part_m") or 0.0) > FAR_FROM_TARGET_M for r in cell)
        to_object = [f["executed_to_target_object_m"] for f in fm if f.get("executed_to_target_object_m") is not None]
        # older records lack the object distance: the count is over those that have it, and says so
        far_object = (f"{sum(d > FAR_FROM_TARGET_M for d in to_object)}" + ("" if len(to_object) == len(cell) else f" of {len(to_object)}")
                      if to_object else "-")
        lines.append(f"| {row} | {METHOD_LABEL.get(method, method)} | {len(cell)} | {sum(r['success'] for r in cell)} | "
                     f"{sum(f['success'] for f in fm)} | {search} | {field} | {close} | {palm} | {far} | {far_object} |")
    return lines


def latex_table(experiments: Experiments, table: str, groups) -> str:
    def esc(s: str) -> str:
        return s.replace("_", r"\_").replace("->", r"$\to$")

    def count(entry, m: str) -> str:
        k, n, _ = entry["cells"][m]
        return f"{k}/{n} & {paper_cell(entry['row'], m)}" if _with_paper(m) else f"{k}/{n}"

    cols = "lll" + "".join("rr" if _with_paper(m) else "r" for m in METHOD_ORDER)
    lines = [r"\begin{tabular}{" + cols + "}", r"\toprule",
             "Pre-train & Demo & Test & "
             + " & ".join(f"{METHOD_LABEL[m]} & paper" if _with_paper(m) else METHOD_LABEL[m] for m in METHOD_ORDER) + r" \\",
             r"\midrule"]
    for entry in table_rows(experiments, table, groups):
        row = entry["row"]
        pre = esc(", ".join(str(r) for r in row.pretrain))
        cells = " & ".join(count(entry, m) for m in METHOD_ORDER)
        lines.append(f"{pre} & {esc(row.demo)} & {esc(row.test)} & {cells} " + r"\\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def _lifted_any_part(record: dict) -> bool:
    return bool(record.get("lift_success"))


def summary_markdown(experiments: Experiments, records: list[dict]) -> str:
    """Every table's trials per method: successes (Wilson 95%), grasps that lifted the target on any part, outcomes."""
    from naf_bench.lift.protocol import OUTCOMES

    rows = {row.name: row for row in experiments.rows}
    mine = [r for r in records if "outcome" in r and r.get("row") in rows]
    seen = {r["outcome"] for r in mine}
    failures = [o for o in OUTCOMES if o != "success" and (o not in LATER_OUTCOMES or o in seen)]
    lines = ["# Summary: every trial of the three tables, by method", "",
             "success = lifted and on the demo's part; *lifted* = the target rose, was held and left the table, on any part.",
             "Paper = the paper's real-robot successes over the same rows. The oracle is each row's ceiling from ground truth.", "",
             "| table | method | success | lifted (any part) | paper | " + " | ".join(failures) + " |",
             "|---|---|---|---|---|" + "---|" * len(failures)]
    labels = {**METHOD_LABEL, **CONTROL_LABEL}
    for table in (*TABLES, "all"):
        for m in labels:
            recs = [r for r in mine if r["method"] == m and (table == "all" or rows[r["row"]].table == table)]
            if not recs:
                continue
            _, n, cell = _cell(recs)
            lifted = sum(_lifted_any_part(r) for r in recs)
            row_names = {r["row"] for r in recs}
            with_paper = [row for row in experiments.rows if row.name in row_names and m in row.paper]
            paper = f"{sum(row.paper[m] for row in with_paper)}/{10 * len(with_paper)}" if with_paper else "-"
            outcomes = Counter(r["outcome"] for r in recs)
            lines.append(f"| {table} | {labels[m]} | {cell} | {lifted}/{n} | {paper} | "
                         + " | ".join(str(outcomes.get(o, 0)) for o in failures) + " |")
    lines += decomposition_lines(mine)
    lines += ["", PRODUCED_BY + ":", ""]
    lines += [f"- {p}" for p in provenance(mine)] if mine else ["- no records yet"]
    return "\n".join(lines) + "\n"


LATER_OUTCOMES = ("launched",)
"""Outcomes newer than the second edition's records (which counted a flung target as dropped): the summary shows
their column only when a record has one, so the tables of older records read as they were written."""


OUTCOME_COLOURS = {"success": "#2e9e57", "slipped": "#9fd39b", "dropped": "#f2b134", "knocked_over": "#8c564b", "missed": "#c9c9c9",
                   "wrong_part": "#8172b2", "launched": "#e377c2", "unreachable": "#c44e52", "penetration": "#dd8452", "sim_error": "#222222"}


def outcomes_figure(experiments: Experiments, records: list[dict]) -> bytes:
    """PNG: stacked bars of trial outcomes, one bar per (table, method)."""
    from naf_bench.lift.protocol import OUTCOMES
    from naf_bench.viz import figure_png_bytes, pyplot

    rows = {row.name: row for row in experiments.rows}
    mine = [r for r in records if "outcome" in r and r.get("row") in rows]
    bars, labels = [], []
    for table in TABLES:
        for m in METHOD_ORDER:
            recs = [r for r in mine if r["method"] == m and rows[r["row"]].table == table]
            if recs:
                bars.append(Counter(r["outcome"] for r in recs))
                labels.append(f"{table}\n{METHOD_LABEL[m].split(' (')[0]}")  # "Oracle", not its long legend label
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(max(5.0, 0.75 * len(bars) + 2.5), 3.8), dpi=110)
    bottom = np.zeros(len(bars))
    for o in OUTCOMES:
        vals = np.array([b.get(o, 0) for b in bars], dtype=float)
        if vals.any():
            ax.bar(range(len(bars)), vals, bottom=bottom, color=OUTCOME_COLOURS.get(o), label=o, width=0.7)
            bottom += vals
    ax.set_xticks(range(len(bars)), labels, fontsize=7)
    ax.set_ylabel("trials")
    ax.set_title("Lift-test outcomes of every trial (naf-bench, simulated)")
    if bars:  # no trial yet: an empty chart without a legend
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return figure_png_bytes(fig)


def write_tables(experiments: Experiments, results: Path, regeneration: bool = True) -> list[Path]:
    """Rebuild every table under ``results/tables`` (per table, summary, comparison, paired, the findings, and the sweeps' wall times from
    ``results/sweeps`` where there are any) and the outcomes figure from ``results/records``; the paths written
    (with the READMEs whose generated blocks changed). ``regeneration`` also writes the whole regeneration's wall
    time (:mod:`naf_bench.eval.regeneration`): off for a folder inside another (the held-out seeds' own)."""
    records = load_records(results)
    groups = group_records(records)
    out = Path(results) / "tables"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for table in TABLES:
        for suffix, text in ((".md", markdown_table(experiments, table, groups, records)), (".tex", latex_table(experiments, table, groups))):
            path = out / f"{table}{suffix}"
            atomic_write_bytes(path, text.encode())
            written.append(path)
    for name, text in (("summary.md", summary_markdown(experiments, records)), ("comparison.md", comparison_markdown(experiments, groups)),
                       ("paired.md", paired_markdown(experiments, groups)), ("findings.md", findings_markdown(experiments, groups))):
        path = out / name
        atomic_write_bytes(path, text.encode())
        written.append(path)
    sweeps = load_sweeps(results)
    if sweeps:  # no sweep measured yet: no file, so a README block keeps what it had
        path = out / "sweeps.md"
        atomic_write_bytes(path, sweeps_markdown(sweeps).encode())
        written.append(path)
    figures = Path(results) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    path = figures / "outcomes.png"
    atomic_write_bytes(path, outcomes_figure(experiments, records))
    written.append(path)
    if regeneration:
        written += write_regeneration(results)
    return written + refresh_readmes(results)


def run_tables(rows, methods, cfg, out: Path, options, trials: int | None = None, log=print,
               seeds: tuple[int, ...] | None = None):
    """Run (or finish: existing records of the same settings are kept) every ``row`` x ``method``, ``trials`` seeds a row
    (default: the row's own seeds, or ``seeds`` for every row when given), as one sweep on ``options.workers`` processes (``options`` is a
    :class:`naf_bench.eval.options.RunOptions`); its wall time goes to ``out/sweeps/`` (:func:`sweeps_markdown`).
    The :class:`naf_bench.eval.runs.SweepResult`."""
    from naf_bench.eval.runs import SweepGroup, run_sweep, summarise

    def row_seeds(row) -> tuple[int, ...]:
        own = tuple(seeds) if seeds else tuple(row.seeds)
        return own[:trials] if trials else own

    groups = [SweepGroup(row, method, row_seeds(row)) for row in rows for method in methods]
    result = run_sweep(groups, cfg, out, resume=True, workers=options.workers, threads=options.threads,
                       device=options.device, plugins=options.plugins, log=log, sweep_log=Path(out) / SWEEPS_DIR,
                       executor=options.executor, ray_address=options.ray_address,
                       group_done=lambda g, records: log(f"{g.method:>9} | {g.row.name}: {summarise(records)}"))
    if result.trials_run:
        log(f"sweep: {result.trials_run} trials run ({result.trials_reused} reused) in {_duration(result.wall_s)} wall "
            f"on {result.processes} process(es)")
    else:
        log(f"sweep: nothing to run ({result.trials_reused} trials already recorded)")
    return result


# -- the wall time of the sweeps -----------------------------------------------------------------------

SWEEPS_DIR = "sweeps"
"""Folder under a results folder with one JSON a sweep (:func:`naf_bench.eval.runs.write_sweep_log`)."""
SWEEPS_SHOWN = 10
"""Sweeps listed in ``tables/sweeps.md`` (the latest)."""


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.1f} min" if seconds < 7200 else f"{seconds / 3600:.2f} h"


def load_sweeps(results: Path) -> list[dict]:
    """Every sweep log under ``results/sweeps``, oldest first (by start time)."""
    import json

    folder = Path(results) / SWEEPS_DIR
    logs = []
    for path in sorted(folder.glob("sweep_*.json")) if folder.is_dir() else []:
        try:
            logs.append(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            from naf_bench.errors import NafBenchError

            raise NafBenchError(f"cannot read sweep log {str(path)!r}: {exc}") from None
    return sorted(logs, key=lambda s: s.get("started_utc", ""))


def sweeps_markdown(sweeps: list[dict]) -> str:
    """A table of the latest sweeps: trials run, processes, wall time as each sweep measured it, busy share."""
    shown = list(reversed(sweeps))[:SWEEPS_SHOWN]
    lines = ["# Sweeps: the wall time of each run of trials, as the run measured it", "",
             "*busy*: the share of the processes' time spent on trials (preparation included) over processes x wall; "
             "*commit*: the code's (+: with uncommitted edits).",
             "A sweep that reused records (resume) ran only the rest; an interrupted one lists what it finished.", "",
             "| started (UTC) | status | trials run | reused | rows x methods | processes x threads | device "
             "| wall | wall / trial | busy | commit |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in shown:
        run, wall, procs = s.get("trials_run", 0), s.get("wall_s", 0.0), s.get("processes", 1)
        busy = sum(s.get("busy_s", [])) / (procs * wall) if wall > 0 and s.get("busy_s") else None
        versions = s.get("versions", {})
        cells = [s.get("started_utc", "-"), s.get("status", "-"), f"{run} of {s.get('trials_total', run)}",
                 s.get("trials_reused", 0), f"{len(s.get('rows', []))} x {len(s.get('methods', []))}",
                 f"{procs} x {s.get('threads', '-')}", s.get("device", "-"), _duration(wall),
                 f"{wall / run:.1f} s" if run else "-", f"{100 * busy:.0f}%" if busy is not None else "-",
                 versions.get("git_commit", "-") + ("+" if versions.get("git_dirty") else "")]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    if len(sweeps) > len(shown):
        lines += ["", f"{len(sweeps) - len(shown)} older sweeps in `{SWEEPS_DIR}/`."]
    lines += ["", f"Produced by `naf-bench tables` from `{SWEEPS_DIR}/*.json` (one a sweep, written by the sweep itself).", ""]
    return "\n".join(lines)


def write_row_pictures(rows, methods, cfg, out: Path) -> list[Path]:
    """``out/figures/rows/<row>__<method>.png``: demo and transferred grasp of each row's first seed, where recorded."""
    from naf_bench.eval.pictures import transfer_figure
    from naf_bench.eval.records import record_path, slug

    folder = Path(out) / "figures" / "rows"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for row in rows:
        for method in methods:
            rec = record_path(out, row.name, method, row.seeds[0])
            if rec.is_file():
                path = folder / f"{slug(row.name)}__{method}.png"
                atomic_write_bytes(path, transfer_figure(rec, cfg))
                written.append(path)
    return written


def typical_trials(experiments: Experiments, records: list[dict], method: str) -> dict[str, dict]:
    """A typical success and a typical failure of ``method`` among the table records: ``{"success": record,
    OUTCOME: record}`` for the success and for the method's most common failure outcome (ties: the earlier in
    OUTCOMES), each the first such trial in table-row order and seed order; a key is absent where no trial has it."""
    from naf_bench.lift.protocol import OUTCOMES

    order = {row.name: i for i, row in enumerate(experiments.rows)}
    mine = sorted((r for r in records if r.get("method") == method and r.get("row") in order and "outcome" in r),
                  key=lambda r: (order[r["row"]], r["seed"]))
    failures = Counter(r["outcome"] for r in mine if r["outcome"] != "success")
    chosen = {}
    if any(r["outcome"] == "success" for r in mine):
        chosen["success"] = next(r for r in mine if r["outcome"] == "success")
    if failures:
        worst = max(failures, key=lambda o: (failures[o], -OUTCOMES.index(o)))
        chosen[worst] = next(r for r in mine if r["outcome"] == worst)
    return chosen


def write_typical_pictures(experiments: Experiments, methods, cfg, out: Path) -> list[Path]:
    """``out/figures/typical/<method>__<outcome>.png``: a typical success and a typical failure of each method
    (:func:`typical_trials`), drawn from their records as the per-row pictures are."""
    from naf_bench.eval.pictures import transfer_figure
    from naf_bench.eval.records import record_path

    records = load_records(out)
    folder = Path(out) / "figures" / "typical"
    written = []
    for method in methods:
        for outcome, rec in typical_trials(experiments, records, method).items():
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"{method}__{outcome}.png"
            atomic_write_bytes(path, transfer_figure(record_path(out, rec["row"], method, rec["seed"]), cfg))
            written.append(path)
    return written


# -- the ablation --------------------------------------------------------------------


def ablation_summary(records: list[dict]) -> dict[tuple[int, bool], list[float]]:
    """Mean query-to-target distances (m) by (number of pre-training scenes, demo scene included)."""
    out: dict[tuple[int, bool], list[float]] = defaultdict(list)
    for r in records:
        if r.get("ablation") and r.get("query_to_target_part_m") is not None:
            out[(r["ablation"]["scenes"], r["ablation"]["with_demo_scene"])].append(r["query_to_target_part_m"])
    return out


def write_ablation(results: Path, records: list[dict]) -> list[Path]:
    """``results/tables/ablation.md`` and ``results/figures/ablation.png`` from ablation records."""
    from naf_bench.viz import figure_png_bytes, pyplot

    summary = ablation_summary(records)
    counts = sorted({k for k, _ in summary})
    lines = ["# Ablation: number of NAF pre-training scenes (paper Fig. 6)", "",
             ("Mean distance (cm) from the optimised hand's query points to the demo's target part (the monkey's right arm) "
              "in the test cloud, over the evaluation scenes (mean +- standard deviation; lower is better)."), "",
             "| pre-training scenes | without the demo scene | with the demo scene |", "|---|---|---|"]
    for k in counts:
        cells = []
        for with_demo in (False, True):
            v = summary.get((k, with_demo), [])
            cells.append(f"{100 * np.mean(v):.1f} +- {100 * np.std(v):.1f} (n={len(v)})" if v else "not run")
        lines.append(f"| {k} | {cells[0]} | {cells[1]} |")
    lines += ["", "Produced by `naf-bench ablate` from `results/ablation/records/`.", ""]
    lines += [f"- {p}" for p in provenance(records)] if records else []
    tables = Path(results) / "tables"
    tables.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(tables / "ablation.md", ("\n".join(lines) + "\n").encode())

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=110)
    for with_demo, colour, label in ((False, "#4c72b0", "demo scene not in pre-training"), (True, "#dd8452", "demo scene in pre-training")):
        xs = [k for k in counts if summary.get((k, with_demo))]
        if xs:
            means = [100 * np.mean(summary[(k, with_demo)]) for k in xs]
            stds = [100 * np.std(summary[(k, with_demo)]) for k in xs]
            ax.errorbar(xs, means, yerr=stds, marker="o", capsize=3, color=colour, label=label)
    ax.set_xlabel("number of pre-training scenes")
    ax.set_ylabel("query points to target part (cm)")
    ax.set_title("NAF pre-training ablation (monkey right arm)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    figures = Path(results) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(figures / "ablation.png", figure_png_bytes(fig))
    return [tables / "ablation.md", figures / "ablation.png"] + write_regeneration(results) + refresh_readmes(results)
