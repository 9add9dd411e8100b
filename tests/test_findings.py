"""The findings (the README's reading) are computed from the records: each sentence follows the counts it states."""

import pytest

from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.findings import findings, findings_markdown
from naf_bench.eval.readme_blocks import readme_blocks
from naf_bench.eval.tables import write_tables


def _records(row, method, successes, trials, failure="dropped"):
    return [{"row": row, "method": method, "seed": s, "outcome": "success" if s < successes else failure,
             "success": s < successes} for s in range(trials)]


@pytest.fixture(scope="module")
def experiments():
    return load_experiments()


def _groups(row, **counts):
    return {(row.name, m): _records(row.name, m, k, 10) for m, k in counts.items()}


def _finding(items, head):
    return next(item for item in items if item.startswith(head))


def test_a_row_under_the_ceiling_bar_is_named(experiments):
    first, second = experiments.rows[0], experiments.rows[1]
    groups = {**_groups(first, oracle=10), **_groups(second, oracle=8)}
    ceiling = _finding(findings(experiments, groups), "**Ceiling.**")
    assert "18/20" in ceiling and "1 row(s) miss the calibration bar of 9/10" in ceiling
    assert second.name.split("/", 1)[1] in ceiling and first.name.split("/", 1)[1] not in ceiling


def test_every_row_at_the_bar_says_so(experiments):
    ceiling = _finding(findings(experiments, _groups(experiments.rows[0], oracle=9)), "**Ceiling.**")
    assert "every row reaches the calibration bar" in ceiling


def test_the_paper_order_holds_only_where_intervals_separate(experiments):
    first, second = experiments.rows[0], experiments.rows[1]
    groups = {**_groups(first, naf=10, sparsedff=1, dff=0), **_groups(second, naf=3, sparsedff=4, dff=2)}
    order = _finding(findings(experiments, groups), "**The paper's order")
    assert "holds on 1 of 2 rows" in order and "not separated on 1" in order and "reversed on 0" in order
    assert "in the paper's order (ties allowed) on 1 of 2 rows" in order


def test_a_paired_difference_is_listed_only_when_significant(experiments):
    row = experiments.rows[0]
    significant = _finding(findings(experiments, _groups(row, naf=10, sparsedff=0, dff=5)), "**Paired")
    assert "1 significant" in significant and "NAF - SparseDFF +100 points" in significant and "NAF - DFF" not in significant
    none = _finding(findings(experiments, _groups(row, naf=5, sparsedff=4, dff=5)), "**Paired")
    assert "none is significant" in none


def test_each_method_line_gives_its_gap_to_the_ceiling_and_the_paper(experiments):
    row = experiments.rows[0]
    text = _finding(findings(experiments, _groups(row, naf=4, oracle=10)), "**Each method")
    assert f"NAF 4/10 [0.17, 0.69] over 1 rows (paper: {row.paper['naf']}/10)" in text
    assert "against the ceiling -60 points on average" in text


def test_failures_are_counted_by_outcome(experiments):
    row = experiments.rows[0]
    groups = {(row.name, "dff"): _records(row.name, "dff", 2, 5, "missed") + _records(row.name, "dff", 0, 3, "dropped")}
    fails = _finding(findings(experiments, groups), "**How they fail**")
    assert "DFF 6 failures of 8 trials (missed 3, dropped 3)" in fails


def test_controls_appear_only_with_their_records(experiments):
    row = experiments.rows[0]
    assert not any(item.startswith("**Controls**") for item in findings(experiments, _groups(row, naf=5)))
    text = _finding(findings(experiments, _groups(row, naf=5, dff_sharp=3)), "**Controls**")
    assert "NAF 5/10 against dff_sharp 3/10" in text and "only NAF 2, only dff_sharp 0" in text


def test_no_records_give_no_findings(experiments):
    assert findings(experiments, {}) == []
    assert "- No records yet." in findings_markdown(experiments, {})


def test_the_findings_block_copies_the_nested_list_from_the_tables(experiments, tmp_path):
    from naf_bench.eval.records import RECORD_VERSION, record_path
    from naf_bench.io import atomic_write_json

    row = experiments.rows[0]
    for method, k in (("naf", 3), ("oracle", 10)):
        for rec in _records(row.name, method, k, 10):
            path = record_path(tmp_path, row.name, method, rec["seed"])
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_json(path, {**rec, "record_version": RECORD_VERSION})
    write_tables(experiments, tmp_path)
    block = readme_blocks(tmp_path)["findings"]
    assert block.startswith("- **Ceiling.**") and "\n  - NAF 3/10" in block
    assert "Produced by" not in block


def test_where_the_hands_end_is_the_median_query_distance_per_table(experiments):
    row = experiments.rows[0]
    recs = [dict(r, query_to_target_part_m=d) for r, d in zip(_records(row.name, "naf", 0, 3), (0.02, 0.40, 0.50))]
    text = _finding(findings(experiments, {(row.name, "naf"): recs}), "**Where the hands end**")
    assert f"NAF {row.table} 40.0" in text


def test_the_feature_match_is_the_median_feature_term_per_table(experiments):
    row = experiments.rows[0]
    recs = [dict(r, optimisation={"terms": {"feature": e}, "feature_scale": 0.07}) for r, e in zip(_records(row.name, "dff", 0, 3), (0.1, 0.3, 0.9))]
    text = _finding(findings(experiments, {(row.name, "dff"): recs}), "**How well the demo's features are matched**")
    assert f"DFF {row.table} 0.30" in text


def test_a_raw_feature_term_is_not_reported_as_normalised(experiments):
    row = experiments.rows[0]
    recs = [dict(r, optimisation={"terms": {"feature": 0.04}, "feature_scale": 1.0}) for r in _records(row.name, "dff", 0, 3)]
    assert not any(i.startswith("**How well") for i in findings(experiments, {(row.name, "dff"): recs}))
