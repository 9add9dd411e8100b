"""The per-row comparison table: the order verdict, the gap to the ceiling, and what `write_tables` writes."""

import pytest

from naf_bench.eval.comparison import (
    HOLDS,
    NOT_RUN,
    NOT_SEPARATED,
    REVERSED,
    comparison_markdown,
    gap_to_ceiling,
    order_verdict,
    separated_above,
)
from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.readme_blocks import readme_blocks
from naf_bench.eval.tables import write_tables


@pytest.mark.parametrize(("naf", "sparsedff", "dff", "verdict"), [
    (10, 2, 0, HOLDS),          # NAF's interval lies above SparseDFF's; SparseDFF and DFF overlap but are in order
    (10, 10, 0, HOLDS),         # a tie is allowed, one separated pair is enough
    (0, 9, 5, REVERSED),        # SparseDFF's interval lies above NAF's
    (5, 0, 10, REVERSED),       # DFF above SparseDFF, though NAF and SparseDFF are in order
    (3, 4, 2, NOT_SEPARATED),   # out of order, but every interval overlaps
    (6, 5, 4, NOT_SEPARATED),   # in order, but nothing separated
    (0, 0, 0, NOT_SEPARATED),
])
def test_order_verdict_on_hand_made_counts(naf, sparsedff, dff, verdict):
    assert order_verdict(((naf, 10), (sparsedff, 10), (dff, 10))) == verdict


def test_order_verdict_needs_every_method_run():
    assert order_verdict(((10, 10), (0, 0), (0, 10))) == NOT_RUN


def test_separation_is_disjoint_wilson_intervals():
    assert separated_above((10, 10), (2, 10)) and not separated_above((2, 10), (10, 10))
    assert not separated_above((2, 10), (0, 10))  # [0.06, 0.51] against [0.00, 0.28]


def test_gap_to_ceiling_is_the_rate_difference_in_percentage_points():
    assert gap_to_ceiling((2, 10), (6, 10)) == "-40 pp"
    assert gap_to_ceiling((1, 3), (0, 10)) == "+33 pp"
    assert gap_to_ceiling((2, 3), (2, 3)) == "0 pp"
    assert gap_to_ceiling((0, 0), (6, 10)) == "-" and gap_to_ceiling((1, 3), (0, 0)) == "-"


def _records(row, method, successes, trials):
    return [{"row": row, "method": method, "seed": s, "outcome": "success" if s < successes else "dropped",
             "success": s < successes} for s in range(trials)]


def test_comparison_table_has_the_rows_with_records_in_order_and_a_totals_line():
    exp = load_experiments()
    first, second = exp.rows[0], exp.rows[8]
    groups = {(first.name, "naf"): _records(first.name, "naf", 10, 10),
              (first.name, "sparsedff"): _records(first.name, "sparsedff", 2, 10),
              (first.name, "dff"): _records(first.name, "dff", 0, 10),
              (first.name, "oracle"): _records(first.name, "oracle", 8, 10),
              (second.name, "oracle"): _records(second.name, "oracle", 3, 3)}
    text = comparison_markdown(exp, groups)
    table = [line for line in text.splitlines() if line.startswith("| ")]
    assert len(table) == 1 + 2 + 1  # header, the two rows with records, the totals
    assert table[1] == (f"| scene | {first.demo} -> {first.test} (pre-training: monkey:100-103) | "
                        f"10/10 [0.72, 1.00] | {first.paper['naf']}/10 | +20 pp | "
                        f"2/10 [0.06, 0.51] | {first.paper['sparsedff']}/10 | -60 pp | "
                        f"0/10 [0.00, 0.28] | {first.paper['dff']}/10 | -80 pp | 8/10 [0.49, 0.94] | holds |")
    assert table[2] == (f"| functional | {second.demo} -> {second.test} (pre-training: nail_hammer:100, rubber_mallet:100) | "
                        f"not run | {second.paper['naf']}/10 | - | not run | {second.paper['sparsedff']}/10 | - | "
                        f"not run | {second.paper['dff']}/10 | - | 3/3 [0.44, 1.00] | not run |")
    # totals: the paper's counts only over the rows each method ran (here the first row)
    assert table[3] == (f"| all | all 2 rows above (sums) | 10/10 [0.72, 1.00] | {first.paper['naf']}/10 | - | "
                        f"2/10 [0.06, 0.51] | {first.paper['sparsedff']}/10 | - | 0/10 [0.00, 0.28] | {first.paper['dff']}/10 | - | "
                        "11/13 [0.58, 0.96] | - |")
    assert "ground truth" in text and "ceiling" in text.split("| table |")[0]


def test_write_tables_writes_the_comparison_and_no_oracle_paper_column(tmp_path):
    from naf_bench.eval.records import record_path, write_record

    exp = load_experiments()
    row = exp.rows[0]
    for method in ("naf", "oracle"):
        for rec in _records(row.name, method, 1, 2):
            write_record(record_path(tmp_path, row.name, method, rec["seed"]), {
                **rec, "lift_success": rec["success"], "backbone": "synthetic",
                "versions": {"naf_bench": "x", "mujoco": "y", "torch": "z"}, "config_hash": "h"})
    paths = write_tables(exp, tmp_path)
    assert tmp_path / "tables" / "comparison.md" in paths
    scene_md = (tmp_path / "tables" / "scene.md").read_text()
    assert "Oracle (ceiling, ground truth) (ours) |\n" in scene_md and "Oracle (ceiling, ground truth) (paper)" not in scene_md
    assert scene_md.count("| 1/2 [0.09, 0.91] |\n") == 1  # the oracle's cell ends the row
    scene_tex = (tmp_path / "tables" / "scene.tex").read_text()
    assert r"\begin{tabular}{lllrrrrrrr}" in scene_tex and "& 1/2 \\\\\n" in scene_tex
    block = readme_blocks(tmp_path)["comparison"]
    assert block.startswith("| table | row") and "| 1/2 [0.09, 0.91] | " in block and "| all |" in block
