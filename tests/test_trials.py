"""End-to-end trials: every method reaches a lift-test outcome; same seed same record; resume; tables from records;
the config hash; plugins in worker processes; the ablation's records."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import Row, SceneRef
from naf_bench.eval.records import record_path
from naf_bench.lift.protocol import OUTCOMES
from naf_bench.methods import METHODS
from naf_bench.paths import PROJECT_ROOT

# A tiny row on the primitives scene: one pre-training scene, the committed smoke demo, few optimisation steps.
ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})
QUIET = {"progress": False, "log": lambda s: None}
TRANSFER_METHODS = [m for m in METHODS.names() if not METHODS.get(m).uses_ground_truth]
"""Every registered method that transfers by its field (the paper's three and the controls), not the oracle."""


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")
    return apply_overrides(BenchConfig(), [
        "optim.steps=4", "optim.restarts=2", "fields.naf.iterations=3", "fields.sparsedff.iterations=3",
        "fields.naf_idw_residual.iterations=3", "fields.dff_sharp.iterations=3", f"fields.cache_dir={cache}",
    ])


@pytest.fixture(scope="module")
def contexts(tiny_config):
    from naf_bench.eval.trials import prepare_row

    return {m: prepare_row(ROW, m, tiny_config) for m in TRANSFER_METHODS}


@pytest.fixture(scope="module")
def seed0_records(contexts):
    """Each method's trial record of seed 0 (run once, shared by the tests that read it)."""
    from naf_bench.eval.trials import run_trial

    return {m: run_trial(ctx, 0) for m, ctx in contexts.items()}


def _stable(record) -> dict:
    """A record's JSON form without its wall-clock timings (the only part that may differ between runs)."""
    record = json.loads(json.dumps(record.to_dict(), default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    del record["timings_s"]
    return record


RECORD_FIELDS_ADDED = {"optimisation": {"feature_scale", "field_evaluation", "steps_run"}}
"""Record fields newer than the committed records, by section: a reader must not need them."""


def _committed_record(kind: str = "records") -> dict:
    from naf_bench.eval.records import read_record

    base = PROJECT_ROOT / "results" / ("ablation/records" if kind == "ablation" else "records")
    return read_record(next(iter(sorted(base.rglob("seed_*.json")))))


@pytest.mark.parametrize("method", TRANSFER_METHODS, ids=TRANSFER_METHODS)
def test_tiny_end_to_end_trial_reaches_a_lift_outcome(seed0_records, tiny_config, method):
    from naf_bench.scene.tasks import scene_for

    record = seed0_records[method].to_dict()
    assert record["outcome"] in OUTCOMES and record["success"] == (record["outcome"] == "success")
    assert record["method"] == method and record["backbone"] == "synthetic" and record["seed"] == 0
    assert record["versions"]["mujoco"] and record["config_hash"]
    # the lift test ran and measured the target's rise and the hand's contacts
    measures = record["measures"]
    assert np.isfinite(measures["height_gain_m"]) and measures["contacts_total"] >= 0
    assert set(measures["reachability"]) == {"grasp", "pregrasp", "lift"}
    # a finite grasp, a rotation, next to the scene's target object
    grasp = {k: np.asarray(v, dtype=float) for k, v in record["grasp"].items()}
    assert grasp["joints"].shape == (22,) and all(np.isfinite(v).all() for v in grasp.values())
    assert np.allclose(grasp["rotation"].T @ grasp["rotation"], np.eye(3), atol=1e-5)
    scene = scene_for(ROW.test, 0, tiny_config.world)
    target = scene.objects[scene.object_index(scene.target) - 1] if scene.target else None
    nearest = min(np.linalg.norm(grasp["position"] - np.asarray(o.pos)) for o in ([target] if target else scene.objects))
    # 4 steps barely move it from its start: 20-30 cm above the cloud's top, over a 20 cm square around its centre
    assert nearest < 0.5, f"palm {nearest:.2f} m from the target"
    assert len(record["optimisation"]["restart_energies"]) == tiny_config.optim.restarts
    assert record["scene_points"] > 0
    # every stage was timed
    timings = record["timings_s"]
    stages = {"sense", "features", "field", "optimise", "select", "lift"}
    assert set(timings) == stages | {"lift_detail", "optimise_detail"} and all(timings[s] > 0 for s in stages)
    assert 0 <= timings["optimise_detail"]["bake"] <= timings["optimise"]


@pytest.mark.parametrize("method", TRANSFER_METHODS, ids=TRANSFER_METHODS)
def test_the_record_names_the_baked_field_path_by_default(seed0_records, method):
    evaluation = seed0_records[method].to_dict()["optimisation"]["field_evaluation"]
    assert evaluation["path"] == "baked" and sum(evaluation["nodes"].values()) > 0
    assert sum(evaluation["queries"].values()) > 0


def test_the_record_names_the_exact_field_path_when_baking_is_off(tiny_config):
    from naf_bench.eval.trials import prepare_row, run_trial

    exact_config = apply_overrides(tiny_config, ["fields.bake.enabled=false"])
    record = run_trial(prepare_row(ROW, "dff", exact_config), 0).to_dict()
    assert record["optimisation"]["field_evaluation"] == {"path": "exact"}
    assert record["config"]["fields"]["bake"]["enabled"] is False


def test_records_keep_the_committed_layout(seed0_records, tmp_path):
    from naf_bench.eval.records import read_record, write_record

    record = seed0_records["dff"]
    committed = _committed_record()
    fresh = record.to_dict()
    assert set(fresh) | {"record_version"} == set(committed)
    for section in ("grasp", "optimisation", "config"):
        # fields added since the committed records were made (optional when read; they come with the regeneration)
        added = RECORD_FIELDS_ADDED.get(section, set())
        assert set(fresh[section]) - added == set(committed[section]) - added
    path = tmp_path / "seed_000.json"
    write_record(path, record)
    assert {k: v for k, v in read_record(path).items() if k != "record_version"} == {**_stable(record), "timings_s": fresh["timings_s"]}


def test_same_seed_gives_the_same_record(contexts):
    from naf_bench.eval.trials import run_trial

    first, second = _stable(run_trial(contexts["dff"], 1)), _stable(run_trial(contexts["dff"], 1))
    assert {"grasp", "optimisation", "measures", "outcome"} <= set(first)
    assert first == second


def test_pretraining_is_reused_from_the_cache(tiny_config, contexts):
    from naf_bench.eval.trials import prepare_row

    again = prepare_row(ROW, "naf", tiny_config)
    assert again.pretrained.from_cache


def test_runs_resume_without_losing_or_repeating_a_trial(tmp_path, tiny_config, monkeypatch):
    from naf_bench.eval import runs

    calls = []
    real = runs.run_trial

    def counting(ctx, seed, *a, **k):
        calls.append(seed)
        if seed == 1 and len(calls) == 2:
            raise KeyboardInterrupt  # killed during the second trial
        return real(ctx, seed, *a, **k)

    monkeypatch.setattr(runs, "run_trial", counting)
    with pytest.raises(KeyboardInterrupt):
        runs.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, **QUIET)
    assert record_path(tmp_path, ROW.name, "dff", 0).is_file() and not record_path(tmp_path, ROW.name, "dff", 1).is_file()
    with pytest.raises(NafBenchError, match="--resume"):
        runs.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, **QUIET)
    records = runs.run_row(ROW, "dff", [0, 1], tiny_config, tmp_path, resume=True, **QUIET)
    assert calls == [0, 1, 1] and [r["seed"] for r in records] == [0, 1]
    other = apply_overrides(tiny_config, ["optim.steps=5"])
    with pytest.raises(NafBenchError, match="other settings"):
        runs.run_row(ROW, "dff", [0, 1], other, tmp_path, resume=True, **QUIET)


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
                                       "summary.md", "comparison.md", "paired.md", "findings.md", "outcomes.png",
                                       "regeneration.md"}
    summary = (tmp_path / "tables" / "summary.md").read_text()
    # one row's paper count out of 10; outcome columns: slipped, dropped (1), missed, wrong_part, ...
    assert f"| scene | NAF | 2/3 [0.21, 0.94] | 2/3 | {row.paper['naf']}/10 | 0 | 1 | 0 |" in summary
    assert "| all | NAF | 2/3" in summary and "SparseDFF" not in summary
    assert (tmp_path / "figures" / "outcomes.png").read_bytes()[:4] == b"\x89PNG"


def test_the_summary_lists_the_control_methods_where_they_have_records_and_no_paper_count(tmp_path):
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.records import write_record
    from naf_bench.eval.tables import write_tables

    exp = load_experiments()
    row = exp.rows[0]
    for method, outcome in (("naf", "success"), ("dff_sharp", "dropped"), ("dff_sharp", "success")):
        seed = len(list((tmp_path / "records").rglob(f"{method}/*.json"))) if (tmp_path / "records").exists() else 0
        write_record(record_path(tmp_path, row.name, method, seed), {
            "row": row.name, "method": method, "seed": seed, "outcome": outcome, "success": outcome == "success",
            "lift_success": outcome == "success",
            "backbone": "synthetic", "versions": {"naf_bench": "x", "mujoco": "y", "torch": "z"}, "config_hash": "h"})
    write_tables(exp, tmp_path)
    summary = (tmp_path / "tables" / "summary.md").read_text()
    assert "| scene | DFF sharpened (control) | 1/2 [0.09, 0.91] | 1/2 | - | 0 | 1 |" in summary
    assert "IDW residual" not in summary  # no records: no line
    assert "dff_sharp" not in (tmp_path / "tables" / "scene.md").read_text()  # not a column of the paper's tables


def test_typical_trials_are_the_first_success_and_the_first_of_the_most_common_failure_in_row_order():
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.tables import typical_trials

    exp = load_experiments()
    first, second = exp.rows[0].name, exp.rows[1].name
    records = [{"row": second, "method": "dff", "seed": 0, "outcome": "success"},
               {"row": first, "method": "dff", "seed": 3, "outcome": "dropped"},
               {"row": first, "method": "dff", "seed": 1, "outcome": "missed"},
               {"row": second, "method": "dff", "seed": 1, "outcome": "dropped"},
               {"row": first, "method": "dff", "seed": 2, "outcome": "success"},
               {"row": first, "method": "naf", "seed": 0, "outcome": "slipped"},
               {"row": "not/a/row", "method": "dff", "seed": 0, "outcome": "success"}]
    chosen = typical_trials(exp, records, "dff")
    assert set(chosen) == {"success", "dropped"}
    assert (chosen["success"]["row"], chosen["success"]["seed"]) == (first, 2)
    assert (chosen["dropped"]["row"], chosen["dropped"]["seed"]) == (first, 3)
    assert typical_trials(exp, records, "naf") == {"slipped": records[5]}
    assert typical_trials(exp, records, "oracle") == {}


def test_methods_registry_is_open_to_new_methods():
    from naf_bench.methods import METHODS, Method

    assert METHODS.names() == ["dff", "dff_sharp", "naf", "naf_idw_residual", "oracle", "sparsedff"]
    with pytest.raises(ValueError, match="already registered"):
        METHODS.register(Method("naf", "dup", field="naf"))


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
    from naf_bench.eval.stages import choose_reachable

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


class _FakeLift(_FakeReach):
    """Also stands in for the lift test itself: the outcome of each palm x."""

    def __init__(self, reachable_x, outcomes):
        super().__init__(reachable_x)
        self.outcomes = {round(x, 3): o for x, o in outcomes.items()}
        self.lifted = []

    def run(self, grasp):
        self.lifted.append(round(float(grasp.position[0]), 3))
        return type("R", (), {"outcome": self.outcomes[self.lifted[-1]]})()


def test_a_ceiling_that_selects_by_lift_executes_the_first_reachable_restart_that_lifts(contexts):
    from naf_bench.eval.stages import choose_reachable

    hand = contexts["dff"].hand
    opt = _three_restarts(hand)  # energies: restart 1 < 2 < 0 (palm x 0.2, 0.3, 0.1)
    xs = {k: round(float(opt.restart_params[k, 0]), 3) for k in range(3)}
    everything = list(xs.values())
    # lowest energy reachable but dropped; the next one lifts; the third is never tried
    test = _FakeLift(everything, {xs[1]: "dropped", xs[2]: "success", xs[0]: "success"})
    chosen, checked = choose_reachable(hand, opt, test, screen_by_lift=True)
    assert chosen.best_restart == 2 and test.lifted == [xs[1], xs[2]]
    assert [c.get("outcome") for c in checked] == ["dropped", "success"]
    # none lifts: the lowest-energy reachable one is executed, every reachable one was lift-tested
    test = _FakeLift([xs[2], xs[0]], {x: "dropped" for x in everything})
    chosen, checked = choose_reachable(hand, opt, test, screen_by_lift=True)
    assert chosen.best_restart == 2 and test.lifted == [xs[2], xs[0]]
    # methods never lift-test in the select stage
    test = _FakeLift(everything, {x: "success" for x in everything})
    chosen, _ = choose_reachable(hand, opt, test)
    assert chosen.best_restart == 1 and test.lifted == []


def test_only_the_oracle_selects_by_lift():
    from naf_bench.methods import METHODS

    assert [m for m in METHODS.names() if METHODS.get(m).selects_by_lift] == ["oracle"]


def test_trial_records_which_restart_was_executed(seed0_records):
    opt = seed0_records["dff"].to_dict()["optimisation"]
    checked = opt["reachability_by_restart"]
    assert checked and checked[0]["restart"] == opt["lowest_energy_restart"]
    assert opt["best_restart"] == checked[-1]["restart"] or opt["best_restart"] == opt["lowest_energy_restart"]


# -- the config hash: what decides a trial's result, nothing else ------------------------------------------


def test_moving_the_pretraining_cache_keeps_the_config_hash(tiny_config, tmp_path):
    from naf_bench.eval.records import config_hash, row_config_hash

    moved = apply_overrides(tiny_config, [f"fields.cache_dir={tmp_path / 'elsewhere'}"])
    assert config_hash(moved) == config_hash(tiny_config)
    assert row_config_hash(moved, ROW) == row_config_hash(tiny_config, ROW)
    assert config_hash(apply_overrides(tiny_config, ["optim.steps=5"])) != config_hash(tiny_config)


def test_the_config_hash_covers_the_files_a_row_reads():
    from naf_bench.eval.demos import load_demo
    from naf_bench.eval.experiments import load_experiments
    from naf_bench.eval.records import row_input_files
    from naf_bench.scene.tasks import TASKS

    row = load_experiments().rows[0]  # its test, pre-training and demo scenes are all task files
    files = {p.resolve() for p in row_input_files(row)}
    task_files = {Path(TASKS.get(t).source).resolve() for t in [row.test, *(r.task for r in row.pretrain), load_demo(row.demo).task]}
    assert (PROJECT_ROOT / "tasks" / f"{row.test}.toml").resolve() in task_files
    assert files == task_files | {(PROJECT_ROOT / "tasks" / "demos" / f"{row.demo}.json").resolve(),
                                  (PROJECT_ROOT / "assets" / "objects" / "index.json").resolve(),
                                  (PROJECT_ROOT / "assets" / "shadow_ur10e" / "ur10e.xml").resolve()}
    # the primitives task is defined in code: no task file; the demo, assets and robot are still hashed
    assert len(row_input_files(ROW)) == 3


def test_editing_a_task_or_demo_file_changes_the_config_hash(tiny_config, tmp_path):
    import shutil

    from naf_bench.eval.records import config_hash

    task = Path(shutil.copy(PROJECT_ROOT / "tasks" / "monkey_in_context.toml", tmp_path / "monkey_in_context.toml"))
    demo = Path(shutil.copy(PROJECT_ROOT / "tasks" / "demos" / "monkey_right_arm.json", tmp_path / "monkey_right_arm.json"))
    before = config_hash(tiny_config, [task, demo])
    assert config_hash(tiny_config, [task, demo]) == before
    task.write_text(task.read_text() + "\n# edited\n")
    after_task = config_hash(tiny_config, [task, demo])
    assert after_task != before
    data = json.loads(demo.read_text())
    data["seed"] += 1
    demo.write_text(json.dumps(data))
    assert config_hash(tiny_config, [task, demo]) not in (before, after_task)


# -- plugins -----------------------------------------------------------------------------------------------

PLUGIN = "naf_bench_test_plugin"


def test_plugin_methods_run_in_worker_processes(tmp_path, tiny_config, monkeypatch):
    import os

    from naf_bench.eval.runs import run_row

    (tmp_path / "plugin").mkdir()
    (tmp_path / "plugin" / f"{PLUGIN}.py").write_text(
        "from naf_bench.methods import METHODS, Method\n"
        "METHODS.register(Method('mine', 'a plugin method: the DFF field', field='dff'))\n")
    monkeypatch.syspath_prepend(str(tmp_path / "plugin"))  # spawned workers start from this process's sys.path
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path / "plugin"), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setattr(METHODS, "_entries", dict(METHODS._entries))  # forget 'mine' after the test
    monkeypatch.delitem(sys.modules, PLUGIN, raising=False)
    try:
        records = run_row(ROW, "mine", [0, 1], tiny_config, tmp_path / "out", workers=2, plugins=(PLUGIN,), **QUIET)
    finally:
        sys.modules.pop(PLUGIN, None)
    assert [r["seed"] for r in records] == [0, 1] and {r["method"] for r in records} == {"mine"}
    assert all(r["outcome"] in OUTCOMES for r in records)
    assert all(record_path(tmp_path / "out", ROW.name, "mine", s).is_file() for s in (0, 1))


def test_a_plugin_that_cannot_be_imported_is_named():
    from naf_bench.plugins import load_plugins

    with pytest.raises(NafBenchError, match="cannot import plugin module 'no_such_plugin_module'"):
        load_plugins(["no_such_plugin_module"])


# -- the ablation ------------------------------------------------------------------------------------------


def test_ablation_record_is_a_lift_free_trial_of_the_committed_layout(contexts):
    from naf_bench.eval.ablation import ablation_trial
    from naf_bench.eval.records import AblationSetting

    record = ablation_trial(contexts["naf"], 0, AblationSetting(1, False)).to_dict()
    committed = _committed_record("ablation")
    assert set(record) | {"record_version"} == set(committed) and "outcome" not in record
    assert record["ablation"] == {"scenes": 1, "with_demo_scene": False}
    assert record["optimisation"]["reachability_by_restart"] is None
    assert set(record["timings_s"]) == {"sense", "features", "field", "optimise", "optimise_detail"}
    assert record["query_to_target_part_m"] is None or 0 <= record["query_to_target_part_m"] < 1


def test_ablation_refuses_records_of_other_settings(tmp_path, tiny_config, monkeypatch):
    from naf_bench.eval import ablation
    from naf_bench.eval.records import read_record, row_config_hash, write_record

    def no_rerun(*a, **k):
        raise AssertionError("the ablation reran a setting instead of refusing its records")

    from naf_bench.eval import runs

    monkeypatch.setattr(runs, "prepare_row", no_rerun)
    (row, _, _), (other_row, _, _) = ablation.ablation_rows(counts=[1], seeds=[0])
    mine = {"row": row.name, "method": "naf", "seed": 0, "config_hash": row_config_hash(tiny_config, row),
            "ablation": {"scenes": 1, "with_demo_scene": False}, "query_to_target_part_m": 0.05}
    write_record(record_path(tmp_path / "ablation", row.name, "naf", 0), mine)
    foreign = record_path(tmp_path / "ablation", other_row.name, "naf", 0)
    write_record(foreign, {**mine, "row": other_row.name, "config_hash": "0123456789abcdef"})
    want = row_config_hash(tiny_config, other_row)
    with pytest.raises(NafBenchError, match=rf"{foreign}.*0123456789abcdef.*{want}.*another --out"):
        ablation.run_ablation(tiny_config, tmp_path, trials=1, counts=[1], log=lambda s: None)
    assert read_record(foreign)["config_hash"] == "0123456789abcdef"  # not replaced


@pytest.mark.slow
def test_ablation_on_two_workers_gives_the_serial_records_and_resumes_without_rerunning(tmp_path, tiny_config):
    from naf_bench.eval import ablation
    from naf_bench.eval.records import load_records

    def lift_free(records):
        return sorted((r["row"], r["seed"], r["query_to_target_part_m"], str(r["grasp"])) for r in records)

    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    ablation.run_ablation(tiny_config, serial, trials=1, counts=[1], log=lambda s: None)
    ablation.run_ablation(tiny_config, parallel, trials=1, counts=[1], log=lambda s: None, workers=2)
    assert len(load_records(serial / "ablation")) == 2  # one scene count, with and without the demo scene
    assert lift_free(load_records(serial / "ablation")) == lift_free(load_records(parallel / "ablation"))
    before = {p: p.stat().st_mtime_ns for p in (parallel / "ablation").rglob("seed_*.json")}
    ablation.run_ablation(tiny_config, parallel, trials=1, counts=[1], log=lambda s: None, workers=2)
    assert {p: p.stat().st_mtime_ns for p in (parallel / "ablation").rglob("seed_*.json")} == before
    assert len(list((parallel / "ablation" / "sweeps").glob("sweep_*.json"))) == 1  # its wall time; the rerun ran nothing
