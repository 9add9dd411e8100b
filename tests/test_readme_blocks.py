"""The numbers in the READMEs come from the tables, and the tables from the committed records."""

import shutil

import pytest

from naf_bench.eval.experiments import load_experiments
from naf_bench.eval.readme_blocks import block_bodies, readme_blocks, refresh_blocks, replace_blocks
from naf_bench.eval.tables import write_tables
from naf_bench.paths import PROJECT_ROOT

RESULTS = PROJECT_ROOT / "results"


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


@pytest.mark.parametrize("readme", ["README.md", "results/README.md"])
def test_committed_readme_blocks_equal_the_committed_tables(readme):
    bodies = block_bodies((PROJECT_ROOT / readme).read_text())
    expected = readme_blocks(RESULTS)
    assert bodies, f"{readme} has no generated blocks"
    for name, body in bodies.items():
        assert body == expected[name], f"{readme}: block {name!r} differs from results/tables (run `naf-bench tables --rebuild-only`)"


def test_committed_tables_are_rebuilt_identically_from_the_committed_records(tmp_path):
    shutil.copytree(RESULTS / "records", tmp_path / "records")
    write_tables(load_experiments(), tmp_path)
    for table in sorted((RESULTS / "tables").glob("*.md")):
        if table.name == "ablation.md":  # made by `naf-bench ablate` from results/ablation/records
            continue
        assert (tmp_path / "tables" / table.name).read_text() == table.read_text(), f"{table.name} is stale"
