"""The feature-quality ablation (issue 14): flaw levels and cells, the [feature_ablation] section, records written and
resumed on a tiny sweep, the table's cells and the generated paragraph."""

import json
import math
import re

import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.errors import NafBenchError
from naf_bench.eval import feature_ablation as fa
from naf_bench.eval.experiments import FeatureAblation, Row, SceneRef, load_experiments, parse_experiments
from naf_bench.eval.records import load_records

# The tiny row of tests/test_trials.py: primitives scenes, the committed smoke demo.
ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0,), {})
METHODS = ("naf", "sparsedff", "dff")


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return apply_overrides(BenchConfig(), [
        "optim.steps=3", "optim.restarts=2", "fields.naf.iterations=2", "fields.sparsedff.iterations=2",
        f"fields.cache_dir={cache}",
    ])


# -- levels and cells -------------------------------------------------------------------------------------


def test_flaw_ranges_are_the_ranges_the_backbone_accepts():
    import dataclasses

    from naf_bench.features.config import FeatureConfig
    from naf_bench.features.synthetic import SyntheticBackbone

    def make(flaw, value):
        return SyntheticBackbone(FeatureConfig(synthetic=dataclasses.replace(FeatureConfig().synthetic, **{flaw: value})))

    for flaw, (lo, hi) in fa.FLAW_RANGES.items():
        make(flaw, lo)
        with pytest.raises(ValueError):
            make(flaw, lo - 0.01)
        if math.isfinite(hi):
            make(flaw, hi)
            with pytest.raises(ValueError):
                make(flaw, hi + 0.01)


def test_levels_are_clipped_multiples_of_the_default_and_level_one_is_one_shared_cell():
    cfg = BenchConfig()
    assert fa.flaw_value(cfg, "drift", 2.0) == pytest.approx(2 * cfg.features.synthetic.drift)
    assert fa.flaw_value(cfg, "symmetric_confusion", 2.0) == 1.0  # 1.8 clipped to the cosine's range
    assert fa.flaw_value(cfg, "boundary_bleed", 2.0) == 2.0
    assert fa.flaw_value(cfg, "view_noise", 0.0) == 0.0
    cells = fa.plan_cells(cfg, [ROW], ["symmetric_confusion", "drift"], [0.0, 0.5, 1.0, 2.0], [0.0, 1.0])
    names = [c.name for c in cells]
    assert len(names) == len(set(names))
    virtual = [c for c in cells if not c.lift]
    assert sum(c.flaw is None for c in virtual) == 1  # x1 of both flaws is the default setting: one cell
    assert len(virtual) == 1 + 2 * 3
    assert [c.name for c in cells if c.lift] == ["lift/symmetric_confusion=0/test/primitives", "lift/default/test/primitives",
                                                 "lift/drift=0/test/primitives"]
    top = next(c for c in cells if c.flaw == "symmetric_confusion" and c.level == 2.0)
    assert top.value == 1.0 and top.clipped
    assert not next(c for c in cells if c.flaw == "drift" and c.level == 2.0).clipped
    assert fa.level_config(cfg, top.flaw, top.value).features.synthetic.symmetric_confusion == 1.0
    assert fa.level_config(cfg, top.flaw, top.value).features.synthetic.drift == cfg.features.synthetic.drift


def test_bad_sweeps_are_refused_with_the_allowed_names():
    cfg = BenchConfig()
    with pytest.raises(NafBenchError, match="unknown flaw 'quality'; allowed: symmetric_confusion"):
        fa.plan_cells(cfg, [ROW], ["quality"], [0.0, 1.0])
    with pytest.raises(NafBenchError, match="is 0"):
        fa.plan_cells(apply_overrides(cfg, ["features.synthetic.drift=0"]), [ROW], ["drift"], [0.0, 1.0])
    with pytest.raises(NafBenchError, match="synthetic backbone"):
        fa.plan_cells(apply_overrides(cfg, ["features.backbone=dinov2"]), [ROW], ["drift"], [0.0, 1.0])


# -- the experiments file -------------------------------------------------------------------------------------


def _experiments(section):
    return {
        "row": [{"name": "r", "table": "scene", "pretrain": ["monkey:1"], "demo": "d", "test": "t", "seeds": [0], "paper": {}}],
        "ablation": {"demo": "d", "evaluate": "t", "seeds": [0], "pretrain_pool": ["monkey:1"], "scene_counts": [1]},
        "feature_ablation": section,
    }


def test_the_feature_ablation_section_is_read_and_checked():
    good = {"rows": ["r"], "methods": ["naf"], "seeds": [0, 1], "flaws": ["drift"], "levels": [0, 1, 2]}
    exp = parse_experiments(_experiments(good), "exp.toml")
    assert exp.feature_ablation == FeatureAblation(("r",), ("naf",), (0, 1), ("drift",), (0.0, 1.0, 2.0), ())
    with pytest.raises(NafBenchError, match=r"\[feature_ablation\]: field 'rows': 'x' is no \[\[row\]\]"):
        parse_experiments(_experiments({**good, "rows": ["x"]}), "exp.toml")
    with pytest.raises(NafBenchError, match="field 'levels': multiples of a default must not be negative"):
        parse_experiments(_experiments({**good, "levels": [-1]}), "exp.toml")
    with pytest.raises(NafBenchError, match="field 'seeds': needs at least one entry"):
        parse_experiments(_experiments({**good, "seeds": []}), "exp.toml")
    without = _experiments(good)
    del without["feature_ablation"]
    assert parse_experiments(without, "exp.toml").feature_ablation is None


def test_the_committed_sweep_names_real_rows_methods_and_flaws():
    from naf_bench.methods import METHODS as REGISTRY

    spec = load_experiments().feature_ablation
    assert set(spec.methods) == set(METHODS) and all(REGISTRY.get(m) for m in spec.methods)
    assert set(spec.flaws) == set(fa.FLAW_RANGES)
    assert {load_experiments().row(r).table for r in spec.rows} == {"scene", "object"}
    assert min(spec.levels) == 0 and max(spec.levels) == 2 and 1.0 in spec.levels
    assert sorted(spec.lift_levels) == [0.0, 1.0, 2.0]


# -- a tiny sweep, end to end ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_sweep(tiny_config, tmp_path_factory):
    """One flaw at two levels (off and the default), the three methods, one seed; lift-free only."""
    out = tmp_path_factory.mktemp("results")
    log = []
    written = fa.run_feature_ablation(tiny_config, out, rows=[ROW], methods=METHODS, seeds=[0], flaws=["view_noise"],
                                      levels=[0.0, 1.0], lift=False, progress=False, log=log.append)
    return out, written, log


@pytest.mark.slow
def test_a_tiny_sweep_writes_one_record_per_cell_method_and_seed(tiny_sweep):
    out, written, log = tiny_sweep
    records = load_records(out / "feature_ablation")
    assert len(records) == 2 * len(METHODS)
    assert {(r["feature_ablation"]["flaw"], r["method"]) for r in records} == {(f, m) for f in ("view_noise", None) for m in METHODS}
    for r in records:
        assert r["row"].startswith("virtual/") and r["feature_ablation"]["row"] == ROW.name
        assert r["query_to_target_part_m"] is not None and r["query_to_target_part_m"] >= 0
        assert "outcome" not in r  # lift-free
        want = 0.0 if r["feature_ablation"]["flaw"] == "view_noise" else BenchConfig().features.synthetic.view_noise
        assert r["config"]["features"]["synthetic"]["view_noise"] == want == r["feature_ablation"]["flaws"]["view_noise"]
    # each flaw level has its own settings, so its own hash (and its own pre-training)
    assert len({r["config_hash"] for r in records if r["method"] == "naf"}) == 2
    assert [p.name for p in written[:2]] == ["table.md", "figure.png"] and all(p.stat().st_size > 0 for p in written)
    assert [p.name for p in written[2:]] == ["regeneration.md"]  # the whole regeneration's wall time, now with this step
    assert "6 to run" in log[0]
    (wall_log,) = (out / "feature_ablation" / "sweeps").glob("run_*.json")  # the run's wall time, as the tables keep theirs
    wall = json.loads(wall_log.read_text())
    assert wall["status"] == "complete" and wall["trials_planned"] == 6 and wall["wall_s"] > 0
    assert wall["flaws"] == ["view_noise"] and wall["methods"] == list(METHODS)


@pytest.mark.slow
def test_a_rerun_resumes_without_repeating_a_trial(tiny_sweep, tiny_config, monkeypatch):
    out, _, _ = tiny_sweep
    files = sorted((out / "feature_ablation" / "records").rglob("seed_*.json"))
    before = {p: p.stat().st_mtime_ns for p in files}

    def no_trial(*args, **kwargs):
        raise AssertionError("a recorded trial ran again")

    monkeypatch.setattr(fa, "virtual_trial", no_trial)
    monkeypatch.setattr(fa, "paired_trial", no_trial)
    log = []
    fa.run_feature_ablation(tiny_config, out, rows=[ROW], methods=METHODS, seeds=[0], flaws=["view_noise"],
                            levels=[0.0, 1.0], lift=False, progress=False, log=log.append)
    assert "6 trials recorded, 0 to run" in log[0]
    assert {p: p.stat().st_mtime_ns for p in files} == before
    assert len(list((out / "feature_ablation" / "sweeps").glob("run_*.json"))) == 1  # nothing ran: no wall-time log


@pytest.mark.slow
def test_records_of_other_settings_are_refused_before_anything_runs(tiny_sweep, tiny_config):
    out, _, _ = tiny_sweep
    other = apply_overrides(tiny_config, ["optim.steps=4"])
    with pytest.raises(NafBenchError, match="other settings"):
        fa.run_feature_ablation(other, out, rows=[ROW], methods=METHODS, seeds=[0], flaws=["view_noise"],
                                levels=[0.0, 1.0], lift=False, progress=False, log=lambda s: None)


@pytest.mark.slow
def test_the_tiny_table_has_a_cell_per_level_and_method(tiny_sweep):
    out, _, _ = tiny_sweep
    text = (out / "feature_ablation" / "table.md").read_text()
    assert f"## {ROW.name}" in text
    assert "| flaw | level | setting | NAF (cm) | SparseDFF (cm) | DFF (cm) |" in text  # no lift run: no lift columns
    for level, setting in (("x0", "0"), ("x1 (default)", "0.08")):
        line = next(ln for ln in text.splitlines() if ln.startswith(f"| `view_noise` | {level} | {setting} |"))
        cells = [c.strip() for c in line.strip("|").split("|")][3:]
        assert len(cells) == 3 and all(re.fullmatch(r"\d+\.\d ± 0\.0 \(n=1\)", c) for c in cells), line
    assert "Under `view_noise`" in text and "one seed" in text


# -- the table and the paragraph from made-up records --------------------------------------------------------


def _record(method, flaw, level, distance_m, seed, lift=False, success=False, row="r"):
    values = dict.fromkeys(fa.FLAW_RANGES, 0.5)
    if flaw is not None:
        values[flaw] = level * 0.5
    out = {"row": f"cell/{flaw}/{level}", "method": method, "seed": seed, "backbone": "synthetic", "versions": {},
           "config_hash": f"{flaw}{level}", "query_to_target_part_m": distance_m,
           "feature_ablation": {"row": row, "flaw": flaw, "level": level, "value": values.get(flaw), "lift": lift,
                                "clipped": (flaw, level) == ("drift", 2.0), "flaws": values}}
    if lift:
        out.update(outcome="success" if success else "slipped", success=success)
    return out


def _made_up():
    """drift hurts DFF by 5 cm and NAF by 1 cm; view_noise hurts NAF by 3 cm and DFF not at all (two seeds each);
    drift's x2 counts as clipped."""
    growth = {("drift", "naf"): 0.01, ("drift", "dff"): 0.05, ("view_noise", "naf"): 0.03, ("view_noise", "dff"): 0.0}
    recs = []
    for seed, jitter in ((0, -0.001), (1, 0.001)):
        for m in ("naf", "dff"):
            recs.append(_record(m, None, 1.0, 0.03 + jitter, seed))
            for flaw in ("drift", "view_noise"):
                for level in (0.0, 2.0):
                    recs.append(_record(m, flaw, level, 0.02 + jitter + growth[(flaw, m)] * level / 2, seed))
            recs.append(_record(m, "drift", 2.0, 0.05, seed, lift=True, success=(m == "naf")))
    return recs


def test_the_paragraph_names_the_method_that_degrades_fastest_under_each_flaw():
    rows, flaws, methods, summary = fa.summarise(_made_up())
    assert flaws == ["drift", "view_noise"] and methods == ["naf", "dff"]
    delta, se, top = fa.degradation(summary, rows, "drift", "dff")
    assert delta == pytest.approx(5.0) and top == 2.0 and se < 0.2
    text = fa.findings(summary, rows, flaws, methods)
    assert "Under `drift`, DFF degrades fastest: its distance changes by +5.0" in text
    assert "Under `view_noise`, NAF degrades fastest: its distance changes by +3.0" in text
    assert "NAF is hurt most by `view_noise`" in text and "DFF is hurt most by `drift`" in text
    assert "not separable" not in text


def test_a_made_up_table_shows_distances_default_rows_and_lift_successes():
    text = fa.markdown(_made_up())
    assert "| flaw | level | setting | NAF (cm) | NAF lifted | DFF (cm) | DFF lifted |" in text
    # the default records fill level x1 of every flaw
    assert "| `drift` | x1 (default) | 0.5 | 3.0 ± 0.1 (n=2) | - | 3.0 ± 0.1 (n=2) | - |" in text
    assert "| `view_noise` | x1 (default) | 0.5 |" in text
    assert "| `drift` | x2 | 1 (clipped) | 3.0 ± 0.1 (n=2) | 2/2 | 7.0 ± 0.1 (n=2) | 0/2 |" in text
    assert "| `drift` | x0 | 0 | 2.0 ± 0.1 (n=2) | - | 2.0 ± 0.1 (n=2) | - |" in text
    png = fa.figure(_made_up())
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_lift_levels_run_full_trials_and_add_lift_columns(tiny_config, tmp_path):
    fa.run_feature_ablation(tiny_config, tmp_path, rows=[ROW], methods=["dff"], seeds=[0], flaws=["view_noise"],
                            levels=[0.0], lift_levels=[0.0], progress=False, log=lambda s: None)
    records = load_records(tmp_path / "feature_ablation")
    lifted = [r for r in records if r["feature_ablation"]["lift"]]
    assert len(records) == 2 and len(lifted) == 1
    virtual = next(r for r in records if not r["feature_ablation"]["lift"])
    # one optimisation gave both records
    assert virtual["optimisation"]["restart_energies"] == lifted[0]["optimisation"]["restart_energies"]
    assert lifted[0]["row"].startswith("lift/") and "outcome" in lifted[0] and "lift" in lifted[0]["timings_s"]
    text = (tmp_path / "feature_ablation" / "table.md").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("| `view_noise` | x0 | 0 |"))
    assert re.search(r"\| \d+\.\d ± 0\.0 \(n=1\) \| [01]/1 \|$", line), line


@pytest.mark.slow
def test_a_paired_trial_gives_the_lift_record_run_trial_gives(tiny_config):
    import dataclasses
    import json

    from naf_bench.eval.trials import prepare_row, run_trial

    ctx = prepare_row(ROW, "dff", tiny_config)
    lift_ctx = dataclasses.replace(ctx, row=dataclasses.replace(ROW, name="lift/" + ROW.name))

    def stable(record, name):
        out = json.loads(json.dumps(record.to_dict(), default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
        del out["timings_s"]
        return {**out, "row": name}

    virtual, lifted = fa.paired_trial(ctx, lift_ctx, 0)
    assert lifted.row == "lift/" + ROW.name and virtual.row == ROW.name and virtual.lift is None
    assert stable(lifted, "x") == stable(run_trial(ctx, 0), "x")
    assert stable(virtual, "x") == stable(fa.virtual_trial(ctx, 0), "x")


def test_the_paragraph_says_when_a_change_is_within_the_seeds_spread_or_not_steady():
    recs = []
    for seed, jitter in ((0, -0.02), (1, 0.02)):  # NAF: +0.5 cm on seeds 4 cm apart; DFF: worst at x1
        recs += [_record("naf", "drift", 0.0, 0.03 + jitter, seed), _record("naf", "drift", 2.0, 0.035 + jitter, seed),
                 _record("dff", "view_noise", 0.0, 0.03, seed), _record("dff", "view_noise", 2.0, 0.05 + jitter / 20, seed),
                 _record("dff", None, 1.0, 0.09 + jitter / 20, seed), _record("naf", None, 1.0, 0.03, seed)]
    rows, flaws, methods, summary = fa.summarise(recs)
    text = fa.findings(summary, rows, flaws, methods)
    assert "Under `drift` no method degrades by more than its seeds' standard error" in text
    assert "Under `view_noise`, DFF degrades fastest" in text
    assert "DFF's distance is largest at x1, not at x2: it does not grow steadily with the flaw." in text


def test_the_seed_bullets_say_what_moves_where_seeds_split_and_which_flaw_changes_nothing():
    recs = []
    for seed, far in ((0, 0.50), (1, 0.05), (2, 0.60)):
        recs += [_record("naf", None, 1.0, far, seed), _record("naf", "drift", 0.0, 0.04, seed),
                 _record("naf", "drift", 2.0, far, seed), _record("dff", None, 1.0, 0.03, seed),
                 _record("dff", "drift", 0.0, 0.03, seed), _record("dff", "drift", 2.0, 0.03, seed),
                 _record("naf", "view_noise", 0.0, far, seed), _record("dff", "view_noise", 0.0, 0.03, seed),
                 _record("dff", "drift", 2.0, 0.03, seed, lift=True, success=seed == 1)]
    rows, flaws, methods, summary = fa.summarise(recs)
    facts = fa.seed_facts(summary, rows, flaws, methods)
    assert facts[0] == ("On `r`, a flaw's levels move the mean distance by more than 1 cm for NAF under `drift` "
                        "(34.3 cm) (largest minus smallest mean over the levels).")
    assert facts[1] == ("NAF's seeds split on `r`: in 3 of 4 settings they end more than 10 cm apart; with every flaw "
                        "at its default, seeds 0, 1, 2 end 50.0, 5.0, 60.0 cm from the part. Its lowest mean there is "
                        "`drift` at x0 (4.0 cm, seeds 4.0-4.0 cm).")
    assert "`view_noise` leaves every distance of `r` the same at all 2 levels." in facts
    assert facts[-1] == "The lift test succeeds in at most 1 of 3 trials in any cell."
    assert "- NAF's seeds split" in fa.markdown(recs)
