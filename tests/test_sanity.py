"""The sanity experiment: the ``[sanity]`` section, its flawless features, its runner and its table."""

from __future__ import annotations

import dataclasses

import pytest

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Sanity, SceneRef, load_experiments, parse_experiments
from naf_bench.eval.options import RunOptions
from naf_bench.eval.sanity import run_sanity, sanity_config, sanity_markdown
from naf_bench.features.config import FLAWS_OFF


def test_the_paper_file_runs_both_monkey_demos_on_the_monkey_alone_for_the_three_methods():
    spec = load_experiments().sanity
    assert spec.demos == ("monkey_back", "monkey_right_arm") and spec.test == "monkey"
    assert spec.methods == ("naf", "sparsedff", "dff") and spec.seeds == tuple(range(10))
    assert [r.name for r in spec.rows()] == ["sanity/monkey_back->monkey", "sanity/monkey_right_arm->monkey"]


def test_sanity_config_turns_every_flaw_and_all_noise_off_keeps_the_rest_and_adds_the_field_minimum():
    cfg = BenchConfig()
    cfg = dataclasses.replace(cfg, features=dataclasses.replace(
        cfg.features, synthetic=dataclasses.replace(cfg.features.synthetic, dim=32)))
    synthetic = sanity_config(cfg).features.synthetic
    assert {k: getattr(synthetic, k) for k in FLAWS_OFF} == FLAWS_OFF
    assert synthetic.dim == 32 and synthetic.position_weight == cfg.features.synthetic.position_weight
    assert sanity_config(cfg).optim.field_minimum  # every failure says whether the field or the search failed
    with pytest.raises(NafBenchError, match="allowed: synthetic"):
        sanity_config(dataclasses.replace(cfg, features=dataclasses.replace(cfg.features, backbone="dinov2")))


def _minimal(**sanity):
    return {"row": [{"name": "r", "table": "scene", "pretrain": ["monkey:1"], "demo": "d", "test": "t", "seeds": [0],
                     "paper": {}}],
            "ablation": {"demo": "d", "evaluate": "t", "seeds": [0], "pretrain_pool": ["monkey:1"], "scene_counts": [1]},
            "demo": [{"name": "d", "task": "monkey", "seed": 2, "target_parts": ["back"]}],
            "sanity": {"demos": ["d"], "test": "monkey", "pretrain": ["monkey:1"], "seeds": [0], "methods": ["dff"],
                       **sanity}}


def test_the_sanity_section_is_read_and_its_demos_must_exist():
    assert parse_experiments(_minimal(), "exp.toml").sanity == Sanity(("d",), "monkey", (SceneRef("monkey", 1),), (0,), ("dff",))
    with pytest.raises(NafBenchError, match=r"exp.toml: \[sanity\]: field 'demos': 'nope' defined by no \[\[demo\]\]"):
        parse_experiments(_minimal(demos=["nope"]), "exp.toml")
    with pytest.raises(NafBenchError, match=r"\[sanity\]: field 'methods': needs at least one entry"):
        parse_experiments(_minimal(methods=[]), "exp.toml")


def test_the_table_counts_each_demo_and_methods_successes_and_names_the_failures():
    spec = Sanity(("a", "b"), "monkey", (), (0, 1), ("dff",))
    rec = lambda row, ok, outcome, fm=None: {"row": f"sanity/{row}->monkey", "method": "dff", "seed": 0,  # noqa: E731
                                             "success": ok, "outcome": outcome, "field_minimum": fm}
    records = [rec("a", True, "success"), rec("a", False, "launched"), rec("b", False, "dropped"), rec("b", False, "dropped")]
    table = sanity_markdown(records, spec)
    assert "| a | dff | 1/2 | launched 1 |" in table and "| b | dff | 0/2 | dropped 2 |" in table
    assert "field minimum" not in table
    records[0]["field_minimum"] = {"success": True}
    assert "| a | dff | 1/2 | launched 1 | 1/1 |" in sanity_markdown(records, spec)


def test_run_sanity_runs_real_trials_with_flawless_features_and_resumes(tmp_path):
    exp = dataclasses.replace(load_experiments(), sanity=Sanity(("primitives_cylinder",), "primitives", (), (0,), ("dff",)))
    written = run_sanity(exp, BenchConfig(), tmp_path, RunOptions(), log=lambda s: None)
    record = next((tmp_path / "sanity" / "records").rglob("seed_000.json"))
    text = record.read_text()
    assert '"quality": 1.0' in text and '"view_noise": 0.0' in text  # the record's config is the flawless one
    assert written == [tmp_path / "sanity" / "README.md"]
    assert "| primitives_cylinder | dff |" in written[0].read_text()
    mtime = record.stat().st_mtime_ns
    run_sanity(exp, BenchConfig(), tmp_path, RunOptions(), log=lambda s: None)  # everything done: nothing reruns
    assert record.stat().st_mtime_ns == mtime
