"""Demo margins: the perturbation sampler, the robust choice of a demo, and the `naf-bench robustness` sweep."""

import json

import numpy as np
import pytest

from naf_bench.eval.demos import Candidate, select_most_robust
from naf_bench.eval.robustness import KINDS, margin_perturbations, perturbations, run_perturbed, sweep_levels
from naf_bench.lift.protocol import Grasp, LiftResult
from naf_bench.optim.config import SynthesisConfig


def _grasp(x: float = 0.0) -> Grasp:
    return Grasp(np.array([x, 0.0, 0.1]), np.eye(3), np.zeros(22))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1))))


@pytest.mark.parametrize("magnitude", [0.005, 0.01, 0.02])
def test_position_perturbations_move_the_palm_exactly_that_far(magnitude):
    g = _grasp()
    for p in perturbations(3, 25, "position", magnitude):
        moved = p.apply(g)
        assert np.linalg.norm(moved.position - g.position) == pytest.approx(magnitude, abs=1e-12)
        assert np.array_equal(moved.rotation, g.rotation) and np.array_equal(moved.joints, g.joints)


@pytest.mark.parametrize("angle", [5.0, 10.0])
def test_rotation_perturbations_turn_the_palm_exactly_that_angle(angle):
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    g = Grasp(np.array([0.1, 0.2, 0.3]), q * np.sign(np.linalg.det(q)), np.zeros(22))
    for p in perturbations(3, 25, "rotation", angle):
        turned = p.apply(g)
        assert _angle_deg(turned.rotation, g.rotation) == pytest.approx(angle, abs=1e-6)
        assert np.array_equal(turned.position, g.position)
        # the turn is about the sampled axis: the axis is fixed by R' R^T
        assert np.allclose((turned.rotation @ g.rotation.T) @ p.direction, p.direction)


def test_perturbations_are_deterministic_per_seed_and_differ_between_seeds():
    a = margin_perturbations(7, 10, 0.01, 5.0)
    b = margin_perturbations(7, 10, 0.01, 5.0)
    c = margin_perturbations(8, 10, 0.01, 5.0)
    assert [p.kind for p in a] == ["position"] * 10 + ["rotation"] * 10
    assert all(np.array_equal(p.direction, q.direction) for p, q in zip(a, b))
    assert not any(np.allclose(p.direction, q.direction) for p, q in zip(a, c))
    # the same directions at every magnitude, so the sweep repeats the demo check
    assert all(np.array_equal(p.direction, q.direction) for p, q in zip(perturbations(7, 10, "position", 0.02), a[:10]))
    dirs = np.array([p.direction for p in perturbations(1, 2000, "position", 0.01)])
    assert np.abs(dirs.mean(axis=0)).max() < 0.06  # spread over the sphere, not one direction


def _result(success: bool, on_part: int = 10, total: int = 10) -> LiftResult:
    return LiftResult("success" if success else "dropped", success=success,
                      measures={"contacts_on_target_parts": on_part, "contacts_total": total})


class FakeLift:
    """A stand-in lift test: each candidate (by its palm x) succeeds within a tolerance of its own pose."""

    def __init__(self, tolerance_m: dict[float, float], share: dict[float, float] | None = None,
                 tolerance_deg: dict[float, float] | None = None):
        self.tolerance_m, self.share, self.calls = tolerance_m, share or {}, 0
        self.tolerance_deg = tolerance_deg or {x: 1e3 * t for x, t in tolerance_m.items()}

    def __call__(self, grasp: Grasp) -> LiftResult:
        self.calls += 1
        home = min(self.tolerance_m, key=lambda x: abs(grasp.position[0] - x))
        offset = np.linalg.norm(grasp.position - _grasp(home).position)
        turned = _angle_deg(grasp.rotation, np.eye(3))
        ok = offset <= self.tolerance_m[home] and turned <= self.tolerance_deg[home]
        return _result(ok, int(round(100 * self.share.get(home, 1.0))), 100)


def _candidates(xs):
    return [Candidate(_grasp(x), {"round": 1, "candidate": k + 1, "energy": float(k), "terms": {}}) for k, x in enumerate(xs)]


CFG = SynthesisConfig(robust_candidates=3, robust_perturbations=6)


def test_selection_keeps_the_more_robust_of_two_lifting_candidates():
    # candidate 1 (lowest energy) lifts only exactly at its pose; candidate 2 survives 1 cm / 5 deg
    fake = FakeLift({0.0: 1e-6, 1.0: 0.02})
    sel = select_most_robust(_candidates([0.0, 1.0]), fake, CFG, log=lambda _: None)
    assert sel.chosen.info["candidate"] == 2
    assert sel.robustness.complete and sel.robustness.successes == 12 and sel.robustness.success_rate == 1.0
    assert [c["successes"] for c in sel.compared] == [0, 12]
    assert sel.tried == ["success", "success"]


def test_selection_applies_the_on_part_bar_stops_early_and_prunes():
    # candidate 1 fails, candidate 2 is robust but 60% on its part, candidate 3 is robust: perfect, so 4 is never tried
    fake = FakeLift({0.0: -1.0, 1.0: 0.02, 2.0: 0.02, 3.0: 0.02}, share={1.0: 0.6})
    sel = select_most_robust(_candidates([0.0, 1.0, 2.0, 3.0]), fake, CFG, log=lambda _: None)
    assert sel.chosen.info["candidate"] == 3
    assert sel.tried == ["dropped", "success", "success"]
    assert "rejected" in sel.compared[0] and sel.compared[0]["on_part_share"] == pytest.approx(0.6)
    # a perfect first candidate ends the search
    sel = select_most_robust(_candidates([0.0, 1.0]), FakeLift({0.0: 0.02, 1.0: 0.02}), CFG, log=lambda _: None)
    assert sel.chosen.info["candidate"] == 1 and len(sel.tried) == 1
    # candidate 1 holds only the offsets (6/12); candidate 2 fails its first 6 runs and is dropped there (6 left cannot beat 6)
    fake = FakeLift({0.0: 0.02, 1.0: 1e-6}, tolerance_deg={0.0: 1.0, 1.0: 1.0})
    sel = select_most_robust(_candidates([0.0, 1.0]), fake, CFG, log=lambda _: None)
    assert sel.chosen.info["candidate"] == 1 and sel.robustness.successes == 6
    assert sel.compared[1]["trials"] == 6 and not sel.compared[1]["complete"]
    assert fake.calls == 2 + 12 + 6
    runs = run_perturbed(FakeLift({0.0: 1e-6}), _grasp(), margin_perturbations(0, 6, 0.01, 5.0), must_exceed=8)
    assert not runs.complete and runs.trials == 4 and runs.successes == 0  # 0 + 8 remaining cannot exceed 8


def test_sweep_counts_add_up_and_the_figure_and_json_are_written(tmp_path):
    from naf_bench.cli import main

    out = tmp_path / "rob"
    assert main(["robustness", "--demo", "primitives_cylinder", "--perturbations", "2", "--out", str(out)]) == 0
    data = json.loads((out / "primitives_cylinder.json").read_text())
    assert [(lv["kind"], lv["magnitude"]) for lv in data["levels"]] == sweep_levels()
    for lv in data["levels"]:
        assert lv["trials"] == 2 == len(lv["runs"]) == sum(lv["outcomes"].values())
        assert lv["successes"] == lv["outcomes"].get("success", 0)
        assert 0 <= lv["wilson_95"][0] <= lv["successes"] / 2 <= lv["wilson_95"][1] <= 1
    assert {lv["kind"] for lv in data["levels"]} == set(KINDS)
    assert data["unperturbed"]["outcome"] == "success"
    assert (out / "primitives_cylinder.png").stat().st_size > 10000


def test_the_summary_covers_every_demo_swept_into_the_folder(tmp_path):
    from naf_bench.cli import main

    out = tmp_path / "rob"
    assert main(["robustness", "--demo", "primitives_cylinder", "--perturbations", "1", "--out", str(out)]) == 0
    earlier = json.loads((out / "primitives_cylinder.json").read_text()) | {"demo": "horse_back"}
    (out / "horse_back.json").write_text(json.dumps(earlier))  # as if swept by an earlier run
    assert main(["robustness", "--demo", "primitives_cylinder", "--perturbations", "1", "--out", str(out)]) == 0
    summary = (out / "summary.md").read_text()
    assert "| horse_back |" in summary and "| primitives_cylinder |" in summary
    assert (out / "summary.png").stat().st_size > 10000
