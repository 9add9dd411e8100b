"""What the tables say, as sentences computed from the per-trial records: the README's reading is never typed by hand.

``results/tables/findings.md`` (written by ``naf-bench tables`` beside the
comparison and paired tables) holds one bullet per finding: the ceiling and
which rows miss the calibration bar, each method's distance from its ceiling
and from the paper, whether the paper's order holds row by row and which
paired differences are significant, how each method fails, and what the
control methods say about where NAF's gain comes from. The READMEs copy the
list between ``findings`` markers (:mod:`naf_bench.eval.readme_blocks`), so a
number a reader sees there is always the records'. Nothing here runs a trial.
"""

from __future__ import annotations

from collections import Counter

from naf_bench.eval.comparison import HOLDS, NOT_RUN, PAPER_ORDER, PRODUCED_BY, REVERSED, count, order_verdict, rate_cell
from naf_bench.eval.experiments import Experiments
from naf_bench.eval.paired import ALPHA, mcnemar_exact, paired_outcomes

CEILING_BAR = 9
"""The calibration issue's bar: the oracle succeeds in at least this many of a row's 10 seeds."""
LABEL = {"naf": "NAF", "sparsedff": "SparseDFF", "dff": "DFF", "oracle": "oracle",
         "dff_sharp": "dff_sharp", "naf_idw_residual": "naf_idw_residual"}
CONTROLS = ("dff_sharp", "naf_idw_residual")
"""The control methods (docs/naf.md): DFF with NAF's learned sharpness, and NAF's former IDW-residual decoder."""


def _short(row) -> str:
    """``"monkey_back -> giraffe (horse, rhino)"``: the row's name without its table."""
    return row.name.split("/", 1)[-1]


def _pp(x: float) -> str:
    return f"{round(100 * x):+d}"


def _rate(c: tuple[int, int]) -> float:
    return c[0] / c[1] if c[1] else float("nan")


def _ceiling(experiments: Experiments, groups) -> str | None:
    ran = [(row, count(groups.get((row.name, "oracle"), []))) for row in experiments.rows]
    ran = [(row, c) for row, c in ran if c[1]]
    if not ran:
        return None
    total = (sum(c[0] for _, c in ran), sum(c[1] for _, c in ran))
    # The bar is "k of 10"; a row run on other seed counts is held to the same share.
    short = [(row, c) for row, c in ran if c[0] < CEILING_BAR * c[1] / 10]
    text = (f"**Ceiling.** The oracle succeeds in {rate_cell(total)} of its trials over {len(ran)} rows; ")
    if short:
        text += (f"{len(short)} row(s) miss the calibration bar of {CEILING_BAR}/10: "
                 + "; ".join(f"{_short(row)} {c[0]}/{c[1]}" for row, c in short) + ".")
    else:
        text += f"every row reaches the calibration bar of {CEILING_BAR}/10."
    return text


def _method_line(experiments: Experiments, groups, method: str) -> str | None:
    ran = [(row, count(groups.get((row.name, method), [])), count(groups.get((row.name, "oracle"), [])))
           for row in experiments.rows]
    ran = [(row, c, o) for row, c, o in ran if c[1]]
    if not ran:
        return None
    total = (sum(c[0] for _, c, _ in ran), sum(c[1] for _, c, _ in ran))
    text = f"{LABEL[method]} {rate_cell(total)} over {len(ran)} rows"
    paper_rows = [row for row, _, _ in ran if method in row.paper]
    if paper_rows:
        text += f" (paper: {sum(row.paper[method] for row in paper_rows)}/{10 * len(paper_rows)})"
    gaps = [_rate(c) - _rate(o) for _, c, o in ran if o[1]]
    if gaps:
        text += (f"; against the ceiling {_pp(sum(gaps) / len(gaps))} points on average (rows from {_pp(min(gaps))} "
                 f"to {_pp(max(gaps))})")
    zero = sum(1 for _, c, _ in ran if c[0] == 0)
    best = max(ran, key=lambda e: (_rate(e[1]), -experiments.rows.index(e[0])))
    text += f"; no success on {zero} of {len(ran)} rows; best row {_short(best[0])} {best[1][0]}/{best[1][1]}."
    return text


def _order(experiments: Experiments, groups) -> str | None:
    verdicts, in_order = {}, 0
    for row in experiments.rows:
        counts = tuple(count(groups.get((row.name, m), [])) for m in PAPER_ORDER)
        verdict = order_verdict(counts)
        if verdict == NOT_RUN:
            continue
        verdicts[row.name] = (row, verdict)
        in_order += all(_rate(a) >= _rate(b) for a, b in zip(counts, counts[1:]))
    if not verdicts:
        return None
    holds = [_short(row) for row, v in verdicts.values() if v == HOLDS]
    reversed_ = [_short(row) for row, v in verdicts.values() if v == REVERSED]
    text = (f"**The paper's order NAF >= SparseDFF >= DFF**, row by row (Wilson intervals of adjacent methods): "
            f"holds on {len(holds)} of {len(verdicts)} rows" + (f" ({'; '.join(holds)})" if holds else ""))
    text += f", reversed on {len(reversed_)}" + (f" ({'; '.join(reversed_)})" if reversed_ else "")
    text += (f", not separated on {len(verdicts) - len(holds) - len(reversed_)}; the raw counts are in the paper's "
             f"order (ties allowed) on {in_order} of {len(verdicts)} rows.")
    return text


def _paired_differences(experiments: Experiments, groups, pairs) -> tuple[list[str], int]:
    """Rows where the exact McNemar test separates a pair at ALPHA ("row: NAF - DFF +60 pp, p 0.03"), and the number
    of (row, pair) comparisons made."""
    found, made = [], 0
    for row in experiments.rows:
        for a, b in pairs:
            pairs_ = paired_outcomes(groups.get((row.name, a), []), groups.get((row.name, b), []))
            if not pairs_:
                continue
            made += 1
            a_only = sum(1 for _, sa, sb in pairs_ if sa and not sb)
            b_only = sum(1 for _, sa, sb in pairs_ if sb and not sa)
            p = mcnemar_exact(a_only, b_only)
            if p < ALPHA:
                found.append(f"{_short(row)}: {LABEL[a]} - {LABEL[b]} {_pp((a_only - b_only) / len(pairs_))} points, "
                             f"p {p:.2g}")
    return found, made


def _paired(experiments: Experiments, groups) -> str | None:
    found, made = _paired_differences(experiments, groups, (("naf", "sparsedff"), ("naf", "dff")))
    if not made:
        return None
    head = f"**Paired over the same seeds** (exact McNemar, {ALPHA:g} level, {made} row x pair comparisons): "
    return head + (f"{len(found)} significant: " + "; ".join(found) + "." if found else "none is significant.")


def _failures(experiments: Experiments, groups, methods) -> str | None:
    names = {row.name for row in experiments.rows}
    parts = []
    for m in methods:
        recs = [r for (row, method), rs in groups.items() if method == m and row in names for r in rs]
        fails = Counter(r["outcome"] for r in recs if r.get("outcome") != "success")
        if not recs or not fails:
            continue
        n_fail = sum(fails.values())
        top = ", ".join(f"{o} {c}" for o, c in fails.most_common(3))
        parts.append(f"{LABEL[m]} {n_fail} failures of {len(recs)} trials ({top})")
    return ("**How they fail** (most common outcomes): " + "; ".join(parts) + ".") if parts else None


def _median_per_table(experiments: Experiments, groups, methods, value) -> list[tuple[str, list[tuple[str, float]]]]:
    """Per method (those with values): (label, [(table, median of ``value(record)`` over its records)]), where
    ``value`` gives a number or None (the record has none)."""
    from statistics import median

    tables = {row.name: row.table for row in experiments.rows}
    out = []
    for m in methods:
        by_table: dict[str, list[float]] = {}
        for (row, method), recs in groups.items():
            if method == m and row in tables:
                by_table.setdefault(tables[row], []).extend(v for r in recs if (v := value(r)) is not None)
        cells = [(t, median(v)) for t in dict.fromkeys(tables.values()) if (v := by_table.get(t))]
        if cells:
            out.append((LABEL[m], cells))
    return out


def _where_hands_end(experiments: Experiments, groups, methods) -> str | None:
    """Median distance from the optimised hand's query points to the target part, per method and table: a hand
    that ends far from the target never had a chance in the lift test, whatever the controller does."""
    def distance(r):
        d = r.get("query_to_target_part_m")
        return None if d is None else float(d)

    parts = [f"{label} " + ", ".join(f"{t} {100 * v:.1f}" for t, v in cells)
             for label, cells in _median_per_table(experiments, groups, methods, distance)]
    if not parts:
        return None
    return ("**Where the hands end** (median distance in cm from the optimised hand's query points to the target part, "
            "per table): " + "; ".join(parts) + ".")


def _normalised(record: dict) -> bool:
    """Whether the record's feature term is in its field's own scale (``normalise_feature_term``: its
    ``feature_scale`` is what it was divided by; 1 when the term was left raw, as before issue 13)."""
    opt = record.get("optimisation", {})
    return "feature" in opt.get("terms", {}) and opt.get("feature_scale", 1.0) != 1.0


def _feature_match(experiments: Experiments, groups, methods) -> str | None:
    """Median feature term of the executed grasp per method and table, in the field's own scale (0: the demo's
    features exactly; about 1: as far apart as two unrelated points of the test scene's field)."""
    def feature(r):
        return float(r["optimisation"]["terms"]["feature"]) if _normalised(r) else None

    parts = [f"{label} " + ", ".join(f"{t} {v:.2f}" for t, v in cells)
             for label, cells in _median_per_table(experiments, groups, methods, feature)]
    if not parts:
        return None
    return ("**How well the demo's features are matched** (median feature term of the executed grasp, in the test "
            "field's own scale: 0 = the demo's features exactly, about 1 = as far apart as two unrelated points): "
            + "; ".join(parts) + ".")


def _controls(experiments: Experiments, groups) -> str | None:
    parts = []
    for control in CONTROLS:
        rows = [row for row in experiments.rows if groups.get((row.name, control)) and groups.get((row.name, "naf"))]
        if not rows:
            continue
        pairs = [p for row in rows for p in paired_outcomes(groups[(row.name, "naf")], groups[(row.name, control)])]
        naf_k = sum(1 for _, a, _ in pairs if a)
        ctl_k = sum(1 for _, _, b in pairs if b)
        a_only = sum(1 for _, a, b in pairs if a and not b)
        b_only = sum(1 for _, a, b in pairs if b and not a)
        parts.append(f"NAF {naf_k}/{len(pairs)} against {control} {ctl_k}/{len(pairs)} on the same {len(rows)} rows' "
                     f"seeds (only NAF {a_only}, only {control} {b_only}; exact McNemar p {mcnemar_exact(a_only, b_only):.2g})")
    if not parts:
        return None
    return ("**Controls** (is a gain attention or sharpening? docs/naf.md): " + "; ".join(parts) + ".")


def findings(experiments: Experiments, groups: dict[tuple[str, str], list[dict]]) -> list[str]:
    """The findings, one string a bullet, from records grouped by (row name, method); empty without records."""
    lines = [_ceiling(experiments, groups)]
    methods = [m for m in (*PAPER_ORDER, *CONTROLS) if any(groups.get((row.name, m)) for row in experiments.rows)]
    per_method = [_method_line(experiments, groups, m) for m in methods]
    if any(per_method):
        lines.append("**Each method against its ceiling and the paper**:\n" + "\n".join(f"  - {p}" for p in per_method if p))
    lines += [_order(experiments, groups), _paired(experiments, groups), _failures(experiments, groups, methods),
              _where_hands_end(experiments, groups, ["oracle", *methods]), _feature_match(experiments, groups, methods),
              _controls(experiments, groups)]
    return [line for line in lines if line]


def findings_markdown(experiments: Experiments, groups: dict[tuple[str, str], list[dict]]) -> str:
    """``tables/findings.md``: a heading, the findings as a bullet list, and where they come from."""
    items = findings(experiments, groups)
    lines = ["# What the tables say", "",
             "Sentences computed from the per-trial records (`naf_bench/eval/findings.py`); every number is the records'.", ""]
    lines += [f"- {item}" for item in items] if items else ["- No records yet."]
    lines += ["", PRODUCED_BY + "."]
    return "\n".join(lines) + "\n"
