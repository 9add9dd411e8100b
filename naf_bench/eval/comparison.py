"""Per row: NAF, SparseDFF and DFF against the row's ceiling (the oracle) and the paper, from the per-trial records alone.

``results/tables/comparison.md`` has one line per experiment row that has
records: each method's successes out of its trials with a Wilson 95% interval,
the paper's count out of 10, the gap to the oracle in percentage points, the
oracle itself, and whether the simulated counts show the paper's order
NAF >= SparseDFF >= DFF. Nothing here runs a trial.
"""

from __future__ import annotations

from itertools import groupby, pairwise

from naf_bench.eval.experiments import Experiments, Row
from naf_bench.eval.metrics import format_rate, wilson_interval

PRODUCED_BY = "Produced by `naf-bench tables` from the per-trial records in the `records/` folder beside this `tables/` folder"
"""The footer of every table: relative, so it is right for the tables' results folder and for the held-out seeds' own."""

PAPER_ORDER = ("naf", "sparsedff", "dff")
"""The methods in the paper's order, best first."""
LABEL = {"naf": "NAF", "sparsedff": "SparseDFF", "dff": "DFF", "oracle": "oracle"}

HOLDS = "holds"
REVERSED = "reversed"
NOT_SEPARATED = "not separated (intervals overlap)"
NOT_RUN = "not run"

Count = tuple[int, int]
"""(successes, trials)."""


def count(records: list[dict]) -> Count:
    """(successes, trials) of a list of trial records."""
    return sum(1 for r in records if r.get("success")), len(records)


def rate_cell(c: Count) -> str:
    """``"k/n [lo, hi]"`` (Wilson 95%), or "not run" for no trials."""
    return format_rate(*c) if c[1] else NOT_RUN


def separated_above(a: Count, b: Count) -> bool:
    """True if ``a``'s Wilson 95% interval lies wholly above ``b``'s (touching intervals overlap)."""
    return wilson_interval(*a)[0] > wilson_interval(*b)[1]


def order_verdict(counts: tuple[Count, Count, Count]) -> str:
    """Whether NAF, SparseDFF, DFF counts (in that order) show the paper's order NAF >= SparseDFF >= DFF.

    "holds": the observed rates are in that order (ties allowed) and at least one adjacent pair's intervals are
    disjoint; "reversed": some adjacent pair is separated the other way (the paper-lower one higher, intervals
    disjoint); otherwise "not separated (intervals overlap)". "not run" where a method has no trials.
    """
    if any(n == 0 for _, n in counts):
        return NOT_RUN
    pairs = list(pairwise(counts))  # (paper-higher, paper-lower)
    if any(separated_above(lower, higher) for higher, lower in pairs):
        return REVERSED
    in_order = all(h[0] / h[1] >= lo[0] / lo[1] for h, lo in pairs)
    if in_order and any(separated_above(higher, lower) for higher, lower in pairs):
        return HOLDS
    return NOT_SEPARATED


def gap_to_ceiling(method: Count, oracle: Count) -> str:
    """The method's success rate minus the oracle's, in whole percentage points (``"-40 pp"``); "-" if either has no trials."""
    if method[1] == 0 or oracle[1] == 0:
        return "-"
    gap = round(100 * (method[0] / method[1] - oracle[0] / oracle[1]))
    return f"{gap:+d} pp" if gap else "0 pp"


def scenes_text(row: Row) -> str:
    """The row's pre-training scenes, consecutive seeds of a task as a range: ``"monkey:100-103"``."""
    parts = []
    for task, refs in groupby(row.pretrain, key=lambda s: s.task):
        seeds = [s.seed for s in refs]
        consecutive = len(seeds) > 2 and seeds == list(range(seeds[0], seeds[0] + len(seeds)))
        parts += [f"{task}:{seeds[0]}-{seeds[-1]}"] if consecutive else [f"{task}:{s}" for s in seeds]
    return ", ".join(parts)


def row_text(row: Row) -> str:
    """``"demo -> test (pre-training: scenes)"``."""
    return f"{row.demo} -> {row.test} (pre-training: {scenes_text(row)})"


LEGEND = ("Per method: successes / trials in naf-bench [Wilson 95% interval]; *paper* = the paper's real-robot count out "
          "of 10; *vs ceiling* = the method's success rate minus the oracle's on the same row, in percentage points. "
          "The oracle is each row's ceiling, not a method: it uses ground truth (the true object pose and parts) and "
          "physics (it lift-tests its candidates). *Paper's order*: holds = the simulated rates are in the order "
          "NAF >= SparseDFF >= DFF and at least one adjacent pair's intervals are disjoint; reversed = some adjacent "
          "pair's intervals are disjoint the other way; otherwise not separated. The last line sums the rows above "
          "(the paper's counts over the rows each method ran; gaps and order are judged per row only).")


def _row_cells(row: Row, counts: dict[str, Count]) -> list[str]:
    cells = [row.table, row_text(row)]
    for m in PAPER_ORDER:
        paper = f"{row.paper[m]}/10" if m in row.paper else "-"
        cells += [rate_cell(counts[m]), paper, gap_to_ceiling(counts[m], counts["oracle"])]
    return cells + [rate_cell(counts["oracle"]), order_verdict(tuple(counts[m] for m in PAPER_ORDER))]


def _totals_cells(ran: list[tuple[Row, dict[str, Count]]]) -> list[str]:
    """Sums over the rows; the paper's counts only over the rows each method ran."""
    def total(m: str) -> Count:
        return sum(c[m][0] for _, c in ran), sum(c[m][1] for _, c in ran)

    cells = ["all", f"all {len(ran)} rows above (sums)"]
    for m in PAPER_ORDER:
        paper_rows = [row for row, c in ran if c[m][1] and m in row.paper]
        paper = f"{sum(row.paper[m] for row in paper_rows)}/{10 * len(paper_rows)}" if paper_rows else "-"
        cells += [rate_cell(total(m)), paper, "-"]
    return cells + [rate_cell(total("oracle")), "-"]


def comparison_markdown(experiments: Experiments, groups: dict[tuple[str, str], list[dict]]) -> str:
    """The comparison table from records grouped by (row name, method): the rows that have records, in the file's order."""
    header = ["table", "row (demo -> test, pre-training)"]
    for m in PAPER_ORDER:
        header += [LABEL[m], f"{LABEL[m]} paper", f"{LABEL[m]} vs ceiling"]
    header += ["oracle (ceiling)", "paper's order NAF >= SparseDFF >= DFF"]
    ran = []
    for row in experiments.rows:
        counts = {m: count(groups.get((row.name, m), [])) for m in (*PAPER_ORDER, "oracle")}
        if any(n for _, n in counts.values()):
            ran.append((row, counts))
    lines = ["# Per row: each method against its ceiling (the oracle) and the paper", "", LEGEND, "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_row_cells(row, counts)) + " |" for row, counts in ran]
    if ran:
        lines.append("| " + " | ".join(_totals_cells(ran)) + " |")
    else:
        lines += ["", "No records yet."]
    lines += ["", PRODUCED_BY + "."]
    return "\n".join(lines) + "\n"
