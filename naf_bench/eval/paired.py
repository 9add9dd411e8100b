"""Paired statistics per row: NAF against SparseDFF and against DFF over the seeds both ran.

Every method of a row runs on the same scene seeds, so two methods' outcomes
pair up by seed. Per row and pair this gives the difference in success rate,
a 95% paired-bootstrap interval of it (seeds resampled with replacement), the
discordant seeds (one method succeeds, the other not) and the exact McNemar
p-value (a two-sided binomial test of the discordant seeds at 1/2), and the
smallest difference that many seeds can show at all: with n seeds, an exact
McNemar test at 5% needs at least d discordant seeds all one way, where d is
the smallest with 2 * 0.5**d < 0.05 (d = 6), so no difference below d/n
(60 points at 10 seeds) can reach significance. Nothing here runs a trial.
"""

from __future__ import annotations

import numpy as np

from naf_bench.eval.comparison import LABEL as METHOD_LABEL
from naf_bench.eval.comparison import PRODUCED_BY, row_text
from naf_bench.eval.experiments import Experiments

PAIRS = (("naf", "sparsedff"), ("naf", "dff"), ("naf", "dff_sharp"), ("naf", "naf_idw_residual"))
"""(method, baseline) pairs compared per row, where both have records: NAF against the paper's baselines, then
against the control methods (docs/naf.md: is a gain attention or sharpening?)."""
LABEL = {**METHOD_LABEL, "dff_sharp": "dff_sharp", "naf_idw_residual": "naf_idw_residual"}
ALPHA = 0.05
"""Two-sided significance level of the exact test and 1 - coverage of the bootstrap interval."""
BOOTSTRAP_SAMPLES = 10_000
"""Paired-bootstrap resamples per row and pair."""
BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's numpy Generator (the same records always give the same table)."""


def paired_outcomes(a: list[dict], b: list[dict]) -> list[tuple[int, bool, bool]]:
    """(seed, success of a, success of b) for every seed both lists hold, by seed."""
    by_seed = {r["seed"]: bool(r.get("success")) for r in b}
    return sorted((r["seed"], bool(r.get("success")), by_seed[r["seed"]]) for r in a if r["seed"] in by_seed)


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Two-sided exact McNemar p-value: the binomial test of ``a_only`` of the discordant pairs at 1/2 (1 for none)."""
    from scipy.stats import binomtest

    n = a_only + b_only
    return 1.0 if n == 0 else float(binomtest(a_only, n, 0.5).pvalue)


def bootstrap_interval(pairs: list[tuple[int, bool, bool]], rng: np.random.Generator,
                       samples: int = BOOTSTRAP_SAMPLES, alpha: float = ALPHA) -> tuple[float, float]:
    """Percentile interval of the mean paired difference (a - b, in [-1, 1]) over seeds resampled with replacement."""
    diff = np.array([int(sa) - int(sb) for _, sa, sb in pairs], dtype=float)
    if diff.size == 0:
        return float("nan"), float("nan")
    means = diff[rng.integers(0, diff.size, size=(samples, diff.size))].mean(axis=1)
    lo, hi = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


def smallest_detectable_difference(n_pairs: int, alpha: float = ALPHA) -> float | None:
    """The smallest success-rate difference an exact McNemar test over ``n_pairs`` seeds can call significant:
    d / n for the fewest discordant pairs d, all one way, with p < alpha; None if even n of n is not enough."""
    for d in range(1, n_pairs + 1):
        if mcnemar_exact(d, 0) < alpha:
            return d / n_pairs
    return None


def _pp(x: float) -> str:
    return f"{round(100 * x):+d}"


def paired_markdown(experiments: Experiments, groups: dict[tuple[str, str], list[dict]]) -> str:
    """The paired table from records grouped by (row name, method): one line per row and pair that share seeds."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    header = ["table", "row (demo -> test, pre-training)", "pair", "seeds", "difference (pp)", "95% bootstrap (pp)",
              "only first / only second", "exact McNemar p", "smallest detectable (pp)"]
    lines = ["# Paired comparisons per row (same seeds)", "",
             "Per row, NAF against each baseline (and each control method, where it ran) over the seeds both ran: the difference of success rates in "
             "percentage points, a 95% paired-bootstrap interval (seeds resampled with replacement, "
             f"{BOOTSTRAP_SAMPLES} resamples, seed {BOOTSTRAP_SEED}), the discordant seeds (first method succeeds and "
             "the second not / the reverse), the two-sided exact McNemar p-value, and the smallest difference that "
             "many seeds can show at 5% at all (all discordant seeds one way).", "",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    rows = 0
    for row in experiments.rows:
        for a, b in PAIRS:
            pairs = paired_outcomes(groups.get((row.name, a), []), groups.get((row.name, b), []))
            if not pairs:
                continue
            a_only = sum(1 for _, sa, sb in pairs if sa and not sb)
            b_only = sum(1 for _, sa, sb in pairs if sb and not sa)
            lo, hi = bootstrap_interval(pairs, rng)
            smallest = smallest_detectable_difference(len(pairs))
            cells = [row.table, row_text(row), f"{LABEL[a]} - {LABEL[b]}", str(len(pairs)),
                     _pp((a_only - b_only) / len(pairs)), f"[{_pp(lo)}, {_pp(hi)}]", f"{a_only} / {b_only}",
                     f"{mcnemar_exact(a_only, b_only):.3g}", "none" if smallest is None else f"{round(100 * smallest)}"]
            lines.append("| " + " | ".join(cells) + " |")
            rows += 1
    if not rows:
        lines += ["", "No paired records yet."]
    lines += ["", PRODUCED_BY + "."]
    return "\n".join(lines) + "\n"
