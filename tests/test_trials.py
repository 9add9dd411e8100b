"""End-to-end trials: every method reaches a lift-test outcome; same seed same record; resume; tables from records."""

import json

import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval.experiments import Row, SceneRef
from naf_bench.eval.records import record_path
from naf_bench.methods import METHODS
from naf_bench.lift.protocol import OUTCOMES

# A tiny row on the primitives scene: one pre-training scene, the committed smoke demo, few optimisation steps.
ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return apply_overrides(BenchConfig(), [
        "optim.steps=4", "optim.restarts=2", "fields.naf.iterations=3", "fields.sparsedff.iterations=3",
        f"fields.cache_dir={cache}",
    ])


@pytest.fixture(scope="module")
def contexts(tiny_config):
    from naf_bench.eval.trials import prepare_row

    return {m: prepare_row(ROW, m, tiny_config) for m in ("naf", "sparsedff", "dff")}


def _stable(record: dict) -> dict:
    record = json.loads(json.dumps(record, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    record.pop("timings_s", None)
    record["measures"] = {k: v for k, v in record["measures"].items()}
    return record


@pytest.mark.parametrize("method", ["naf", "sparsedff", "dff"], ids=["naf", "sparsedff", "dff"])
def test_tiny_end_to_end_trial_reaches_a_lift_outcome(contexts, method):
    from naf_bench.eval.trials import run_trial

    record = run_trial(contexts[method], 0)
    assert record["outcome"] in OUTCOMES
    assert record["method"] == method and record["backbone"] == "synthetic"
    assert set(record["timings_s"]) >= {"sense", "features", "field", "optimise", "lift"}
    assert record["versions"]["mujoco"] and record["config_hash"]
    assert len(record["grasp"]["joints"]) == 22


def test_same_seed_gives_the_same_record(contexts):
    from naf_bench.eval.trials import run_trial

    assert _stable(run_trial(contexts["dff"], 1)) == _stable(run_trial(contexts["dff"], 1))


def test_pretraining_is_reused_from_the_cache(tiny_config, contexts):
    from naf_bench.eval.trials import prepare_row

    again = prepare_row(ROW, "naf", tiny_config)
    assert again.pretrained.from_cache


def test_runs_resume_without_losing_or_repeating_a_trial(tmp_path, tiny_config, monkeypatch):
    from naf_bench.errors import NafBenchError
    from naf_bench.eval import trials

    calls = []
    real = trials.run_trial

    def counting(ctx, seed, *a, **k):
        calls.append(seed)
        if seed == 1 and len(calls) == 2:
            raise KeyboardInterrupt  # killed during the second trial
        return real(ctx, seed, *a, **k)

    monkeypatch.setattr(trials, "run_trial", counting)
    with pytest.raises(KeyboardInterrupt):
        trials.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, progress=False, log=lambda s: None)
    assert record_path(tmp_path, ROW.name, "dff", 0).is_file() and not record_path(tmp_path, ROW.name, "dff", 1).is_file()
    with pytest.raises(NafBenchError, match="--resume"):
        trials.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, progress=False, log=lambda s: None)
    records = trials.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, resume=True, progress=False, log=lambda s: None)
    assert calls == [0, 1, 1] and [r["seed"] for r in records] == [0, 1]
    other = apply_overrides(tiny_config, ["optim.steps=5"])
    with pytest.raises(NafBenchError, match="other settings"):
        trials.run_row(ROW, "dff", [0, 1], other, tmp_path, resume=True, progress=False, log=lambda s: None)


def test_tables_are_rebuilt_from_records_alone(tmp_path):
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.records import write_record
    from naf_bench.eval.tables import write_tables

    exp = load_experiments()
    row = exp.rows[0]
    for seed, outcome in enumerate(["success", "dropped", "success"]):
        write_record(record_path(tmp_path, row.name, "naf", seed), {
            "row": row.name, "method": "naf", "seed": seed, "outcome": outcome, "success": outcome == "success",
            "lift_success": outcome == "success",
            "backbone": "synthetic", "versions": {"naf_bench": "x", "mujoco": "y", "torch": "z"}, "config_hash": "h"})
    paths = write_tables(exp, tmp_path)
    scene_md = (tmp_path / "tables" / "scene.md").read_text()
    assert "2/3 [0.21, 0.94]" in scene_md and "10/10" in scene_md and "not run" in scene_md
    assert "dropped 1" in scene_md and "backbone: synthetic (3)" in scene_md
    assert {p.name for p in paths} == {"scene.md", "scene.tex", "object.md", "object.tex", "functional.md", "functional.tex",
                                       "summary.md", "outcomes.png"}
    summary = (tmp_path / "tables" / "summary.md").read_text()
    # one row's paper count out of 10; outcome columns: slipped, dropped (1), missed, wrong_part, ...
    assert f"| scene | NAF | 2/3 [0.21, 0.94] | 2/3 | {row.paper['naf']}/10 | 0 | 1 | 0 |" in summary
    assert "| all | NAF | 2/3" in summary and "SparseDFF" not in summary
    assert (tmp_path / "figures" / "outcomes.png").read_bytes()[:4] == b"\x89PNG"


def test_methods_registry_is_open_to_new_methods():
    from naf_bench.methods import Method, register_method

    assert METHODS.names() == ["dff", "naf", "sparsedff"]
    with pytest.raises(ValueError, match="already registered"):
        register_method(Method("naf", "dup", field="naf"))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "--task", "nowhere"], "unknown task 'nowhere'"),
        (["run", "--method", "magic"], "unknown method 'magic'"),
        (["run", "--demo", "unicorn_back"], "unknown demo 'unicorn_back'"),
        (["run", "--backbone", "resnet"], "unknown backbone 'resnet'"),
        (["run", "--task", "dinosaur"], "test task of no table row"),
    ],
    ids=["task", "method", "demo", "backbone", "no-row"],
)
def test_bad_run_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, message):
    from naf_bench.cli import main

    out = tmp_path / "out"
    assert main(argv + ["--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


class _FakeReach:
    """Stands in for the lift test's IK: only the restarts whose palm x is listed are reachable."""

    def __init__(self, reachable_x):
        self.reachable_x = [round(x, 3) for x in reachable_x]
        self.asked = []

    def reachability(self, grasp):
        self.asked.append(round(float(grasp.position[0]), 3))
        ok = self.asked[-1] in self.reachable_x
        return {"grasp": "ok" if ok else "did not converge", "pregrasp": "ok" if ok else "not tried",
                "lift": "ok" if ok else "not tried"}


def _three_restarts(hand):
    import numpy as np
    import torch

    from naf_bench.optim.transfer import OptimResult, select_restart

    params = hand.pack(np.array([[0.1, 0, 0.2], [0.2, 0, 0.2], [0.3, 0, 0.2]]), np.repeat(np.eye(3)[None], 3, 0),
                       np.zeros((3, 22)))
    result = OptimResult(params=params[0], position=np.zeros(3), rotation=np.eye(3), joints=np.zeros(22), energy=0.0,
                         terms={}, restart_energies=[3.0, 1.0, 2.0], best_restart=0, restart_params=torch.as_tensor(params),
                         restart_terms={"feature": [3.0, 1.0, 2.0]})
    return select_restart(hand, result, 1)


def test_the_lowest_energy_reachable_restart_is_executed(contexts):
    from naf_bench.eval.trials import choose_reachable

    hand = contexts["dff"].hand
    opt = _three_restarts(hand)
    assert opt.best_restart == 1 and opt.energy == 1.0
    reach = _FakeReach([0.1, 0.3])  # restart 1 (lowest energy) unreachable; 2 beats 0 on energy
    chosen, checked = choose_reachable(hand, opt, reach)
    assert chosen.best_restart == 2 and chosen.energy == 2.0 and chosen.terms == {"feature": 2.0}
    assert abs(chosen.position[0] - 0.3) < 1e-6
    assert [c["restart"] for c in checked] == [1, 2]
    # nothing reachable: the lowest-energy restart stays, every restart was tried
    chosen, checked = choose_reachable(hand, opt, _FakeReach([]))
    assert chosen.best_restart == 1 and [c["restart"] for c in checked] == [1, 2, 0]


def test_trial_records_which_restart_was_executed(contexts):
    from naf_bench.eval.trials import run_trial

    opt = run_trial(contexts["dff"], 0)["optimisation"]
    checked = opt["reachability_by_restart"]
    assert checked and checked[0]["restart"] == opt["lowest_energy_restart"]
    assert opt["best_restart"] == checked[-1]["restart"] or opt["best_restart"] == opt["lowest_energy_restart"]
