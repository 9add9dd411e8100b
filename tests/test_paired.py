"""Paired statistics: exact McNemar, the paired bootstrap, the smallest detectable difference, and the table."""

from __future__ import annotations

import numpy as np
import pytest

from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.paired import (bootstrap_interval, mcnemar_exact, paired_markdown, paired_outcomes,
                                   smallest_detectable_difference)


def _records(successes: list[bool], seeds=None) -> list[dict]:
    seeds = range(len(successes)) if seeds is None else seeds
    return [{"seed": s, "success": ok} for s, ok in zip(seeds, successes)]


def test_outcomes_pair_only_the_seeds_both_methods_ran():
    a = _records([True, False, True], seeds=[0, 1, 2])
    b = _records([False, False], seeds=[1, 2])
    assert paired_outcomes(a, b) == [(1, False, False), (2, True, False)]


@pytest.mark.parametrize("a_only, b_only, p", [(0, 0, 1.0), (6, 0, 0.03125), (5, 0, 0.0625), (3, 3, 1.0)],
                         ids=["none", "six-one-way", "five-one-way", "balanced"])
def test_exact_mcnemar_is_the_binomial_test_of_discordant_pairs(a_only, b_only, p):
    assert mcnemar_exact(a_only, b_only) == pytest.approx(p)


def test_ten_seeds_cannot_detect_less_than_sixty_points():
    assert smallest_detectable_difference(10) == pytest.approx(0.6)
    assert smallest_detectable_difference(5) is None
    assert smallest_detectable_difference(100) == pytest.approx(0.06)


def test_bootstrap_interval_is_seeded_and_brackets_the_difference():
    pairs = paired_outcomes(_records([True] * 7 + [False] * 3), _records([False] * 8 + [True] * 2))
    lo, hi = bootstrap_interval(pairs, np.random.default_rng(0))
    assert (lo, hi) == bootstrap_interval(pairs, np.random.default_rng(0))
    assert lo < 0.5 < hi and -1 <= lo and hi <= 1


def test_paired_table_has_a_line_per_row_and_pair_with_records():
    experiments = load_experiments()
    row = experiments.rows[0]
    groups = {(row.name, "naf"): _records([True] * 6 + [False] * 4),
              (row.name, "sparsedff"): _records([False] * 10),
              (row.name, "dff"): _records([True] * 6 + [False] * 4)}
    text = paired_markdown(experiments, groups)
    lines = [line for line in text.splitlines() if line.startswith(f"| {row.table} |")]
    assert len(lines) == 2
    assert "| NAF - SparseDFF | 10 | +60 |" in lines[0] and "| 6 / 0 | 0.0312 | 60 |" in lines[0]
    assert "| NAF - DFF | 10 | +0 |" in lines[1] and "| 0 / 0 | 1 |" in lines[1]
