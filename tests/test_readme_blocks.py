"""The numbers in the READMEs come from the tables, and the tables from the committed records.

The committed-results checks read ``results/`` and the READMEs under the project root, or under
``$NAF_BENCH_CHECK_ROOT`` if set (a copy of a consistent results folder, e.g. one extracted with
``git archive HEAD results README.md``).
"""

import os
import shutil
from pathlib import Path

import pytest

from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.readme_blocks import (
    block_bodies,
    readme_blocks,
    refresh_blocks,
    replace_blocks,
)
from naf_bench.eval.tables import write_tables
from naf_bench.paths import PROJECT_ROOT

ROOT = Path(os.environ.get("NAF_BENCH_CHECK_ROOT", PROJECT_ROOT))
RESULTS = ROOT / "results"


def test_replace_blocks_changes_only_the_text_between_markers():
    text = "intro\n<!-- summary:begin (note) -->\nold\nlines\n<!-- summary:end -->\noutro\n<!-- ablation:begin -->\nkeep\n<!-- ablation:end -->\n"
    new = replace_blocks(text, {"summary": "| a |\n|---|\n| 1 |"})
    assert new == "intro\n<!-- summary:begin (note) -->\n| a |\n|---|\n| 1 |\n<!-- summary:end -->\noutro\n<!-- ablation:begin -->\nkeep\n<!-- ablation:end -->\n"
    assert block_bodies(new) == {"summary": "| a |\n|---|\n| 1 |", "ablation": "keep"}


def test_refresh_blocks_leaves_a_file_without_markers_untouched(tmp_path):
    path = tmp_path / "README.md"
    path.write_text("no blocks here\n")
    assert refresh_blocks(path, {"summary": "| x |"}) is False
    assert path.read_text() == "no blocks here\n"
    assert refresh_blocks(tmp_path / "missing.md", {"summary": "| x |"}) is False


def test_summary_all_block_keeps_only_the_all_rows(tmp_path):
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "summary.md").write_text("# t\n\n| table | m |\n|---|---|\n| scene | NAF |\n| all | NAF |\n\nfooter\n")
    blocks = readme_blocks(tmp_path)
    assert blocks["summary"] == "| table | m |\n|---|---|\n| scene | NAF |\n| all | NAF |"
    assert blocks["summary-all"] == "| table | m |\n|---|---|\n| all | NAF |"


def test_the_generalisation_blocks_come_from_the_held_out_seeds_results_folder(tmp_path):
    (tmp_path / "tables").mkdir()
    (tmp_path / "tables" / "summary.md").write_text("| table | m |\n|---|---|\n| all | table seeds |\n")
    (tmp_path / "generalisation" / "tables").mkdir(parents=True)
    (tmp_path / "generalisation" / "tables" / "summary.md").write_text("| table | m |\n|---|---|\n| all | held out |\n")
    blocks = readme_blocks(tmp_path)
    assert blocks["generalisation"] == "| table | m |\n|---|---|\n| all | held out |"
    assert "table seeds" in blocks["summary"] and "generalisation-paired" not in blocks


@pytest.mark.parametrize("readme", ["README.md", "results/README.md"])
def test_committed_readme_blocks_equal_the_committed_tables(readme):
    bodies = block_bodies((ROOT / readme).read_text())
    expected = readme_blocks(RESULTS)
    assert bodies, f"{readme} has no generated blocks"
    for name, body in bodies.items():
        assert name in expected, f"{readme}: block {name!r} has no source table in results/tables"
        assert body == expected[name], f"{readme}: block {name!r} differs from results/tables (run `naf-bench tables --rebuild-only`)"


def test_results_readme_has_the_summary_and_comparison_blocks():
    assert {"summary", "comparison"} <= set(block_bodies((RESULTS / "README.md").read_text()))


@pytest.mark.parametrize("folder", ["results", "results/generalisation"])
def test_committed_tables_are_rebuilt_identically_from_the_committed_records(folder, tmp_path):
    """Every table `naf-bench tables` writes (per table .md/.tex, summary, comparison, paired, findings, sweeps) is
    committed and up to date, for the tables' seeds and for the held-out generalisation seeds."""
    results = ROOT / folder
    assert (results / "records").is_dir(), f"{folder}/records is missing: the committed results are incomplete"
    shutil.copytree(results / "records", tmp_path / "records")
    if (results / "sweeps").is_dir():  # the sweeps' wall times (tables/sweeps.md) come from the sweeps' own logs
        shutil.copytree(results / "sweeps", tmp_path / "sweeps")
    write_tables(load_experiments(), tmp_path)
    rebuilt = sorted(p.name for p in (tmp_path / "tables").iterdir())
    rebuilt = [name for name in rebuilt if name != "regeneration.md"]  # of the whole folder: its own test below
    # ablation: `naf-bench ablate`; regeneration: every step's records, not only the tables'
    committed = sorted(p.name for p in (results / "tables").iterdir() if p.name not in ("ablation.md", "regeneration.md"))
    assert "comparison.md" in rebuilt and committed == rebuilt, f"{folder}/tables differs in its files (run `naf-bench tables --rebuild-only`)"
    for name in rebuilt:
        assert (tmp_path / "tables" / name).read_text() == (results / "tables" / name).read_text(), f"{folder}/tables/{name} is stale"


def test_the_committed_regeneration_wall_times_equal_what_the_records_and_logs_give():
    from naf_bench.eval.regeneration import regeneration_markdown

    path = RESULTS / "tables" / "regeneration.md"
    assert path.is_file(), "tables/regeneration.md is not committed (run `naf-bench tables --rebuild-only`)"
    assert path.read_text() == regeneration_markdown(RESULTS), "tables/regeneration.md is stale (run `naf-bench tables --rebuild-only`)"


def test_the_feature_ablation_blocks_copy_every_row_table_and_the_generated_reading(tmp_path):
    (tmp_path / "feature_ablation").mkdir()
    (tmp_path / "feature_ablation" / "table.md").write_text(
        "# title\n\nintro\n\n## scene/a\n\n| flaw | x |\n|---|---|\n| drift | 1 |\n\n## object/b\n\n| flaw | x |\n|---|---|\n"
        "| drift | 2 |\n\n## What it shows (generated from the numbers above)\n\nNAF degrades\nfastest.\n\nProduced by.\n")
    blocks = readme_blocks(tmp_path)
    assert blocks["feature-ablation"] == ("**scene/a**\n\n| flaw | x |\n|---|---|\n| drift | 1 |\n\n"
                                          "**object/b**\n\n| flaw | x |\n|---|---|\n| drift | 2 |")
    assert blocks["feature-ablation-reading"] == "NAF degrades\nfastest."


def test_the_committed_feature_ablation_table_equals_what_its_records_give():
    from naf_bench.eval.feature_ablation import markdown
    from naf_bench.eval.records import load_records

    path = RESULTS / "feature_ablation" / "table.md"
    assert path.is_file(), "feature_ablation/table.md is not committed (run `naf-bench ablate-features`)"
    assert (RESULTS / "feature_ablation" / "records").is_dir(), "feature_ablation/records is not committed"
    expected = markdown(load_records(RESULTS / "feature_ablation"))
    assert path.read_text() == expected, "feature_ablation/table.md is stale (run `naf-bench ablate-features`)"
