"""The field-minimum diagnostic: the trial's optimisation restarted from the ground-truth grasp, lift-tested."""

import numpy as np
import pytest

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval.experiments import Row, SceneRef
from naf_bench.lift.protocol import OUTCOMES

# the tiny same-object row of test_trials: demo and test grasp the same primitives scene's cylinder
ROW = Row("test/primitives", "scene", (SceneRef("primitives", 1),), "primitives_cylinder", "primitives", (0, 1), {})


@pytest.fixture(scope="module")
def dff_context(tmp_path_factory):
    from naf_bench.eval.trials import prepare_row

    cfg = apply_overrides(BenchConfig(), ["optim.steps=4", "optim.restarts=2", "optim.field_minimum=true",
                                          f"fields.cache_dir={tmp_path_factory.mktemp('cache')}"])
    return prepare_row(ROW, "dff", cfg)


def test_the_diagnostic_is_off_by_default():
    assert BenchConfig().optim.field_minimum is False


def test_a_trial_with_the_diagnostic_records_a_lift_tested_descent_from_the_moved_demo(dff_context):
    from naf_bench.eval.trials import run_trial

    record = run_trial(dff_context, 0).to_dict()
    fm = record["field_minimum"]
    assert fm["start"] == "moved_demo" and fm["outcome"] in OUTCOMES and fm["success"] == (fm["outcome"] == "success")
    assert np.isfinite(fm["energy"]) and fm["executed_energy"] == pytest.approx(record["optimisation"]["energy"])
    assert fm["energy_gap"] == pytest.approx(fm["executed_energy"] / fm["energy"] - 1.0)
    assert 0 <= fm["steps_run"] <= dff_context.cfg.optim.steps and fm["moved_m"] >= 0 and fm["turned_deg"] >= 0


def test_without_steps_the_field_minimum_stays_at_the_truth(dff_context):
    import dataclasses

    from naf_bench.eval import stages
    from naf_bench.eval.field_minimum import field_minimum, truth_grasp
    from naf_bench.eval.stages import SceneRequest
    from naf_bench.lift.protocol import LiftTest

    cfg = dataclasses.replace(dff_context.cfg, optim=dataclasses.replace(dff_context.cfg.optim, steps=0))
    ctx = dataclasses.replace(dff_context, cfg=cfg)
    sensed = stages.sense(SceneRequest(ROW.test, 1), cfg)
    featured = stages.features(sensed, ctx.backbone, cfg)
    scene_field = stages.field(featured, ctx.method, ctx.pretrained, cfg)
    executed = stages.transfer(scene_field, ctx).result
    fm = field_minimum(scene_field, sensed, ctx, executed)
    truth = truth_grasp(sensed, ctx, LiftTest(sensed.scene, sensed.scene.target, ctx.demo.target_parts, cfg))
    assert fm["steps_run"] == 0 and fm["moved_m"] < 1e-5 and fm["turned_deg"] < 0.05
    assert fm["executed_from_truth_m"] == pytest.approx(float(np.linalg.norm(executed.position - truth.position)))
    # the whole target object includes the target part, so the hand is no farther from it than from the part
    to_part = stages.target_part_distance(ctx.hand, ctx.demo.target_parts, featured, executed)
    assert 0 < fm["executed_to_target_object_m"] <= to_part



def _record(row, method, success, fm_success, gap, off_m=0.01, off_deg=10.0, to_part_m=0.03, to_object_m=0.02):
    fm = {"success": fm_success, "energy_gap": gap, "executed_from_truth_m": off_m, "executed_from_truth_deg": off_deg}
    if to_object_m is not None:
        fm["executed_to_target_object_m"] = to_object_m
    return {"row": row, "method": method, "outcome": "success" if success else "dropped", "success": success,
            "query_to_target_part_m": to_part_m, "field_minimum": fm}


def test_the_tables_split_each_failure_into_the_searchs_and_the_fields():
    from naf_bench.eval.tables import decomposition_lines

    row = "scene/monkey_back->monkey_in_context"
    records = [_record(row, "dff", True, True, 0.0), _record(row, "dff", False, True, 0.05, 0.03, 30.0),
               _record(row, "dff", False, False, 0.01, 0.02, 20.0, 0.5, 0.45),
               _record(row, "dff", False, True, -0.1, 0.04, 40.0, 0.12, 0.04)]
    lines = decomposition_lines(records)
    # 4 trials, 1 lift, field minimum lifts 3; failures: 2 the search's, 1 the field's; 3 within 2% or below;
    # median palm error 2.5 cm and 25 deg; two hands over 10 cm from the target part (50 and 12 cm), one of them
    # also from the target object (45 cm; the other lies 4 cm from another part of it)
    assert lines[-1].endswith("| 4 | 1 | 3 | 2 | 1 | 3 | 2.5 cm, 25 deg | 2 | 1 |") and row in lines[-1]
    older = records[:3] + [_record(row, "dff", False, True, -0.1, 0.04, 40.0, 0.12, None)]
    assert decomposition_lines(older)[-1].endswith("| 2 | 1 of 3 |")  # a record without the object distance
    assert decomposition_lines([{k: v for k, v in r.items() if k != "field_minimum"} for r in records]) == []


def test_the_oracle_grasp_is_cached_in_a_fresh_cache_folder_and_read_back(dff_context, tmp_path, monkeypatch):
    """A cache folder without ground_truth/ yet (a new machine) gets one; the second call reads the file, running
    nothing. The oracle's own work is stubbed: what is tested is the cache."""
    import dataclasses

    from naf_bench.eval import field_minimum as fm
    from naf_bench.eval import stages
    from naf_bench.methods import METHODS

    cfg = dataclasses.replace(dff_context.cfg, fields=dataclasses.replace(dff_context.cfg.fields, cache_dir=str(tmp_path)))
    ctx = dataclasses.replace(dff_context, cfg=cfg)
    chosen = type("R", (), {"position": np.array([0.1, 0.2, 0.3]), "rotation": np.eye(3), "joints": np.zeros(22)})()
    calls = []
    monkeypatch.setattr(fm, "software_versions", lambda: {"git_commit": "abc", "git_dirty": False})
    monkeypatch.setattr(type(METHODS.get("oracle")), "transfer", lambda self, *a, **k: calls.append(1) or "result")
    monkeypatch.setattr(stages, "ground_truth", lambda sensed, ctx: None)
    monkeypatch.setattr(stages, "choose_reachable", lambda *a, **k: (chosen, [{"outcome": "success"}]))
    sensed = type("S", (), {"request": stages.SceneRequest("primitives", 3)})()
    first = fm._oracle_grasp(sensed, ctx, None)
    assert list((tmp_path / "ground_truth").glob("*.json")) and first.lifted and first.source == "oracle"
    again = fm._oracle_grasp(sensed, ctx, None)
    assert len(calls) == 1 and np.allclose(again.position, [0.1, 0.2, 0.3]) and again.lifted
