import pytest

from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import load_experiments, parse_experiments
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
        (lambda d: d["row"][0].pop("demo"), "missing field 'demo'"),
        (lambda d: d["row"][0].update(table="chairs"), "field 'table' is 'chairs'"),
        (lambda d: d["row"][0].update(pretrain=["monkey"]), "not of the form task:seed"),
        (lambda d: d["row"][0].update(seeds=[]), "field 'seeds'"),
        (lambda d: d["ablation"].update(scene_counts=[5]), "scene_counts exceed"),
    ],
    ids=["missing-demo", "bad-table", "bad-scene-ref", "no-seeds", "too-many-scenes"],
)
def test_malformed_experiments_name_the_bad_field(mutate, message):
    data = _minimal()
    mutate(data)
    with pytest.raises(NafBenchError, match=message):
        parse_experiments(data, "exp.toml")


def test_records_round_trip(tmp_path):
    path = record_path(tmp_path, "scene/monkey_back->horse_in_context", "naf", 3)
    assert path.name == "seed_003.json" and slug("scene/a->b") == "scene__a-to-b"
    write_record(path, {"outcome": "success", "seed": 3})
    assert read_record(path)["outcome"] == "success"
    path.write_text("{broken")
    with pytest.raises(NafBenchError, match="cannot read trial record"):
        read_record(path)
