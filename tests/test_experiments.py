import dataclasses

import pytest

from naf_bench import cli
from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval import demos
from naf_bench.eval.demos import demo_synthesis_config
from naf_bench.eval.experiments import Ablation, DemoSpec, Row, SceneRef, load_experiments, parse_experiments
from naf_bench.eval.records import read_record, record_path, slug, write_record


def test_the_eleven_rows_of_the_paper_are_defined():
    exp = load_experiments()
    assert len(exp.rows) == 11
    assert [sum(r.table == t for r in exp.rows) for t in ("scene", "object", "functional")] == [3, 5, 3]
    assert all(len(r.seeds) == 10 and set(r.paper) == {"naf", "sparsedff", "dff"} for r in exp.rows)


def _minimal():
    return {
        "row": [{"name": "r", "table": "scene", "pretrain": ["monkey:1"], "demo": "d", "test": "t", "seeds": [0], "paper": {"naf": 1}}],
        "ablation": {"demo": "d", "evaluate": "t", "seeds": [0], "pretrain_pool": ["monkey:1"], "scene_counts": [1]},
    }


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["row"][0].pop("demo"), "exp.toml: row 'r': field 'demo': missing (required)"),
        (lambda d: d["row"][0].update(table="chairs"), "field 'table' is 'chairs'"),
        (lambda d: d["row"][0].update(pretrain=["monkey"]), "not of the form task:seed"),
        (lambda d: d["row"][0].update(seeds=[]), "field 'seeds'"),
        (lambda d: d["ablation"].update(scene_counts=[5]), "scene_counts exceed"),
        # values of the wrong type (a TypeError or ValueError, not a named field, before one routine read them)
        (lambda d: d["ablation"].update(scene_counts=["3"]), "[ablation]: field 'scene_counts[0]': expected an integer, got '3'"),
        (lambda d: d["ablation"].update(scene_counts=[]), "[ablation]: field 'scene_counts': needs at least one count"),
        (lambda d: d["row"][0].update(paper={"naf": "ten"}), "row 'r': field 'paper.naf': expected an integer, got 'ten'"),
        (lambda d: d["row"][0].update(pretrain=[7]), "row 'r': field 'pretrain[0]': expected a string, got 7"),
        (lambda d: d.update(demo=[{"name": "d", "task": "t", "seed": 0, "target_parts": ["back"], "target": 3}]),
         "demo 'd': field 'target': expected a string, got 3"),
        (lambda d: d.update(rows=[]), "exp.toml: field 'rows': unknown field; allowed: row, ablation, demo"),
        (lambda d: d["row"][0].update(colour="red"), "row 'r': field 'colour': unknown field"),
        (lambda d: d["row"][0].pop("name"), "exp.toml: row 1: field 'name': missing (required)"),
    ],
    ids=["missing-demo", "bad-table", "bad-scene-ref", "no-seeds", "too-many-scenes", "text-count", "no-counts",
         "text-paper-count", "number-scene-ref", "number-target", "unknown-top-level", "unknown-row-field", "no-name"],
)
def test_malformed_experiments_name_the_bad_field(mutate, message):
    data = _minimal()
    mutate(data)
    with pytest.raises(NafBenchError) as info:
        parse_experiments(data, "exp.toml")
    assert message in str(info.value)


def test_the_experiments_file_is_read_into_its_dataclasses():
    data = _minimal()
    data["demo"] = [{"name": "d", "task": "monkey", "seed": 2, "target_parts": ["back"]}]
    exp = parse_experiments(data, "exp.toml")
    assert exp.rows == (Row("r", "scene", (SceneRef("monkey", 1),), "d", "t", (0,), {"naf": 1}),)
    assert exp.ablation == Ablation("d", "t", (0,), (SceneRef("monkey", 1),), (1,))
    assert exp.demos == (DemoSpec("d", "monkey", 2, ("back",), None),)


def test_a_demo_states_its_own_synthesis_settings_and_unknown_ones_are_refused():
    data = _minimal()
    data["demo"] = [{"name": "d", "task": "monkey", "seed": 2, "target_parts": ["back"],
                     "synthesis": {"max_palm_tilt_deg": 30, "rounds": 3}}]
    spec = parse_experiments(data, "exp.toml").demos[0]
    syn = demo_synthesis_config(spec, BenchConfig())
    assert syn.max_palm_tilt_deg == 30.0 and syn.rounds == 3 and isinstance(syn.rounds, int)
    assert syn.steps == BenchConfig().synthesis.steps  # the rest keeps the defaults
    # a field set on the command line (make-demos --set synthesis.rounds=7) wins over the demo's own
    cli = BenchConfig(synthesis=dataclasses.replace(BenchConfig().synthesis, rounds=7))
    syn = demo_synthesis_config(spec, cli, keep=["rounds"])
    assert syn.rounds == 7 and syn.max_palm_tilt_deg == 30.0
    data["demo"][0]["synthesis"] = {"max_tilt": 30}
    with pytest.raises(NafBenchError, match="demo 'd'.*synthesis.*unknown setting 'max_tilt'; allowed: .*max_palm_tilt_deg"):
        parse_experiments(data, "exp.toml")


def test_records_round_trip(tmp_path):
    path = record_path(tmp_path, "scene/monkey_back->horse_in_context", "naf", 3)
    assert path.name == "seed_003.json" and slug("scene/a->b") == "scene__a-to-b"
    write_record(path, {"outcome": "success", "seed": 3})
    assert read_record(path)["outcome"] == "success"
    path.write_text("{broken")
    with pytest.raises(NafBenchError, match="cannot read trial record"):
        read_record(path)


def test_generalisation_seeds_are_read_and_must_be_held_out():
    data = _minimal()
    data["generalisation"] = {"seeds": [50, 51]}
    assert parse_experiments(data, "exp.toml").generalisation_seeds == (50, 51)
    data["generalisation"] = {"seeds": [0, 51]}  # seed 0 is the row's own
    with pytest.raises(NafBenchError, match=r"\[generalisation\].*\[0\] are also table seeds"):
        parse_experiments(data, "exp.toml")
    data["generalisation"] = {"seeds": []}
    with pytest.raises(NafBenchError, match="needs at least one seed"):
        parse_experiments(data, "exp.toml")


def test_the_paper_file_holds_ten_generalisation_seeds_disjoint_from_every_use():
    exp = load_experiments()
    held_out = set(exp.generalisation_seeds)
    assert len(held_out) == 10
    used = {s for r in exp.rows for s in r.seeds} | set(exp.ablation.seeds)
    used |= {ref.seed for r in exp.rows for ref in r.pretrain} | {d.seed for d in exp.demos}
    assert not held_out & used


def test_make_demos_passes_the_synthesis_fields_set_on_the_command_line_as_winning(tmp_path, monkeypatch):
    # the synthesis itself is stubbed: what is tested is that --set synthesis.X reaches make_demos as a field to keep
    seen = {}

    def fake(names, cfg, folder, log, keep):
        seen.update(names=names, tilt=cfg.synthesis.max_palm_tilt_deg, keep=list(keep))
        return {n: True for n in names}

    monkeypatch.setattr(demos, "make_demos", fake)
    argv = ["make-demos", "--only", "monkey_back", "--out", str(tmp_path),
            "--set", "synthesis.max_palm_tilt_deg=45", "--set", "optim.steps=3"]
    assert cli.main(argv) == 0
    assert seen == {"names": ["monkey_back"], "tilt": 45.0, "keep": ["max_palm_tilt_deg"]}
