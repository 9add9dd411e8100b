"""The oracle (each row's ceiling, from ground truth): registered like every method, handed the ground truth only by
the transfer stage, the demo moved by the true pose on the same object, the synthesiser elsewhere, end to end."""

import json

import numpy as np
import torch

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.eval.demos import load_demo
from naf_bench.geometry import quat_to_mat
from naf_bench.lift.protocol import OUTCOMES
from naf_bench.methods import METHODS, GroundTruth
from naf_bench.scene.tasks import scene_for

CHEAP = ["optim.steps=4", "optim.restarts=2", "synthesis.steps=4", "synthesis.restarts=3", "synthesis.oracle_rounds=2"]


def _truth(demo_name: str, test_task: str, seed: int) -> GroundTruth:
    demo = load_demo(demo_name)
    return GroundTruth(scene_for(test_task, seed), demo, scene_for(demo.task, demo.seed))


def _in_object_frame(placed, position, rotation):
    """A palm pose (world) in the frame of a placed object."""
    r = quat_to_mat(np.asarray(placed.quat))
    return r.T @ (np.asarray(position) - np.asarray(placed.pos)), r.T @ np.asarray(rotation)


def test_the_oracle_is_a_registered_method_that_says_it_uses_ground_truth():
    oracle = METHODS.get("oracle")
    assert oracle.uses_ground_truth and "ground truth" in oracle.description
    assert not oracle.field_kind().needs_pretraining
    assert not any(METHODS.get(m).uses_ground_truth for m in METHODS.names() if m != "oracle")
    from naf_bench.eval.tables import METHOD_LABEL, METHOD_ORDER

    assert "oracle" in METHOD_ORDER and "ground truth" in METHOD_LABEL["oracle"]


def test_same_object_oracle_is_the_demo_moved_by_the_true_pose():
    """monkey_back -> monkey_in_context: the palm sits on the test monkey as the demo's sat on the demo monkey."""
    truth = _truth("monkey_back", "monkey_in_context", 3)
    assert truth.same_object
    oracle, cfg = METHODS.get("oracle"), apply_overrides(BenchConfig(), CHEAP)
    from naf_bench.hand.model import hand_model_for

    hand = hand_model_for(cfg)
    result = oracle.transfer(hand, None, None, None, cfg, torch.Generator().manual_seed(3), ground_truth=truth)
    chosen = oracle.restart(hand, result, result.best_restart)
    demo = truth.demo
    want_p, want_r = _in_object_frame(truth.demo_target, demo.grasp.position, demo.grasp.rotation)
    got_p, got_r = _in_object_frame(truth.target, chosen.position, chosen.rotation)
    assert np.abs(got_p - want_p).max() < 1e-9 and np.abs(got_r - want_r).max() < 1e-9
    assert np.array_equal(chosen.joints, demo.grasp.joints)
    assert len(result.restart_energies) == 1 and np.isfinite(result.energy) and set(result.terms) >= {"contact", "pen"}


def test_cross_object_oracle_synthesises_on_the_test_objects_part_reproducibly():
    """horse_back -> giraffe: the synthesiser's candidates on the giraffe's back, lowest energy first, seeded."""
    truth = _truth("horse_back", "giraffe", 1)
    assert not truth.same_object
    oracle, cfg = METHODS.get("oracle"), apply_overrides(BenchConfig(), CHEAP)
    from naf_bench.hand.model import hand_model_for

    hand = hand_model_for(cfg)
    first = oracle.transfer(hand, None, None, None, cfg, torch.Generator().manual_seed(1), ground_truth=truth)
    again = oracle.transfer(hand, None, None, None, cfg, torch.Generator().manual_seed(1), ground_truth=truth)
    assert len(first.restart_energies) == cfg.synthesis.oracle_rounds * cfg.synthesis.restarts == len(first.candidates)
    assert first.energy == min(first.restart_energies) and first.restart_energies == again.restart_energies
    assert torch.equal(first.restart_params, again.restart_params)
    for k, cand in enumerate(first.candidates):
        picked = oracle.restart(hand, first, k)
        assert picked.best_restart == k and picked.energy == first.restart_energies[k]
        assert np.array_equal(picked.position, cand.position) and np.array_equal(picked.joints, cand.joints)
    giraffe = truth.target
    assert np.linalg.norm(first.position - np.asarray(giraffe.pos)) < 0.4


def test_only_methods_that_use_ground_truth_are_handed_it(monkeypatch):
    from naf_bench.eval import stages

    seen = {}

    class Spy:
        def __init__(self, uses):
            self.uses_ground_truth = uses

        def transfer(self, *args, **kwargs):
            seen[self.uses_ground_truth] = (args, kwargs)
            return "result"

    monkeypatch.setattr(stages, "ground_truth", lambda sensed, ctx: "the truth")
    featured = type("F", (), {"sensed": type("S", (), {"request": stages.SceneRequest("primitives", 0)})(),
                              "features": type("P", (), {"points": np.zeros((1, 3))})()})()
    scene_field = stages.SceneField(featured, None, 0.0)
    for uses in (False, True):
        ctx = type("C", (), {"method": Spy(uses), "hand": "the hand", "demo_features": "the demo features", "cfg": "cfg",
                             "demo_distances": "the demo distances", "demo": type("D", (), {"grasp": "the demo grasp"})()})()
        assert stages.transfer(scene_field, ctx).result == "result"
    # every method gets the test scene's field and cloud and the one-shot demo; only a ceiling also gets the truth
    demo = {"demo_grasp": "the demo grasp", "demo_distances": "the demo distances"}
    for uses in (False, True):
        args, kwargs = seen[uses]
        assert args[:5] == ("the hand", None, "the demo features", featured.features.points, "cfg")
        assert isinstance(args[5], torch.Generator) and len(args) == 6
        assert kwargs == (demo if not uses else {**demo, "ground_truth": "the truth"})


def test_oracle_run_end_to_end_on_a_same_object_row(tmp_path):
    """`naf-bench run --method oracle` on monkey_back -> monkey_in_context, one trial: a lift outcome, and the executed
    grasp is the demo moved by the true pose."""
    from naf_bench.cli import main
    from naf_bench.eval.records import read_record

    out = tmp_path / "out"
    argv = ["run", "--task", "monkey_in_context", "--demo", "monkey_back", "--method", "oracle", "--trials", "1",
            "--seed", "2", "--out", str(out)]
    for setting in CHEAP + ["lift.hold_time_s=0.5", "lift.lift_time_s=0.8"]:
        argv += ["--set", setting]
    assert main(argv) == 0
    (path,) = list(out.rglob("seed_*.json"))
    record = read_record(path)
    assert record["method"] == "oracle" and record["outcome"] in OUTCOMES and record["seed"] == 2
    assert record["success"] == (record["outcome"] == "success")
    truth = _truth("monkey_back", "monkey_in_context", 2)
    want_p, want_r = _in_object_frame(truth.demo_target, truth.demo.grasp.position, truth.demo.grasp.rotation)
    got_p, got_r = _in_object_frame(truth.target, record["grasp"]["position"], record["grasp"]["rotation"])
    assert np.abs(got_p - want_p).max() < 1e-9 and np.abs(got_r - want_r).max() < 1e-9
    assert np.allclose(record["grasp"]["joints"], truth.demo.grasp.joints, atol=0, rtol=0)
    opt = record["optimisation"]
    assert opt["restart_energies"] == [opt["energy"]] and opt["reachability_by_restart"]
    json.dumps(record)  # a plain JSON record
