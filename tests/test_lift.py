"""The lift test: every outcome category from a real physics run, the grasp controller, determinism, and recordings.

World frame: z up from the table top (m); the palm's -y axis is its normal (the approach direction).
"""

import numpy as np
import pytest

from naf_bench.config import BenchConfig
from naf_bench.eval.demos import demo_synthesis_config, load_demo, palm_tilt_deg, replay_demo
from naf_bench.eval.experiments import load_experiments
from naf_bench.lift.controller import CLOSE_DIRECTION
from naf_bench.lift.protocol import OUTCOMES, Grasp, LiftTest
from naf_bench.scene.tasks import scene_for



@pytest.fixture(scope="module")
def demo():
    return load_demo("primitives_cylinder")


@pytest.fixture(scope="module")
def lift(demo):
    return LiftTest(scene_for(demo.task, demo.seed), demo.target, demo.target_parts, BenchConfig())


def _without_timings(result):
    d = result.to_dict()
    d.pop("timings_s")
    return d


def test_committed_demo_passes_with_measured_terms(lift, demo):
    result = lift.run(demo.grasp)
    assert result.outcome == "success", result.reason
    m = result.measures
    assert m["height_gain_m"] >= 0.15 and m["hold_drift_m"] < 0.03
    assert m["target_in_hand"] and not m["target_on_table"]
    assert m["contacts_on_target_parts"] > m["contacts_total"] / 2
    assert result.lift_success and result.semantic_success and result.success


def test_same_inputs_give_the_same_record(lift, demo):
    assert _without_timings(lift.run(demo.grasp)) == _without_timings(lift.run(demo.grasp))


def test_grasp_in_empty_air_is_missed(lift, demo):
    up = Grasp(demo.grasp.position + np.array([0.0, 0.0, 0.25]), demo.grasp.rotation, demo.grasp.joints)
    result = lift.run(up)
    assert result.outcome == "missed" and not result.success


def test_good_grasp_on_a_distractor_is_wrong_part(demo):
    other = LiftTest(scene_for(demo.task, demo.seed), "sphere", ["body"], BenchConfig())
    result = other.run(demo.grasp)
    assert result.outcome == "wrong_part", result.reason
    assert result.measures["height_gain_by_object_m"]["cylinder"] >= 0.15


def test_palm_inside_the_object_is_penetration(lift, demo):
    # 3 cm further along the palm normal (the palm's -y axis) drives the palm into the cylinder
    deeper = Grasp(demo.grasp.position - 0.03 * demo.grasp.rotation[:, 1], demo.grasp.rotation, demo.grasp.joints)
    result = lift.run(deeper)
    assert result.outcome == "penetration", result.reason
    assert result.measures["penetration_m"] > lift.lift_cfg.penetration_limit_m
    assert result.measures["penetration_geom"].startswith("cylinder/")


def test_palm_inside_the_table_is_penetration(lift):
    # palm facing down (palm -y = world -z), fingers along +x, palm origin at the table top over a free spot
    down = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    result = lift.run(Grasp(np.array([0.15, 0.3, 0.0]), down, np.zeros(22)))
    assert result.outcome == "penetration", result.reason
    assert result.measures["penetration_geom"] == "table" and "table" in result.reason


def test_fingertips_inside_the_object_with_the_palm_clear_are_not_penetration(lift, demo):
    # the demo's palm pose with every closing joint 0.5 rad further in: the closed fingertips sit centimetres inside
    # the cylinder (the first design's pre-check on the closed hand rejected this), the palm is where the demo's is
    curled = Grasp(demo.grasp.position, demo.grasp.rotation, demo.grasp.joints + 0.5 * CLOSE_DIRECTION)
    result = lift.run(curled)
    assert result.measures["closed_hand_penetration_m"] > 0.02
    assert result.measures["penetration_m"] < lift.lift_cfg.penetration_limit_m
    assert result.outcome not in ("penetration", "unreachable"), result.reason


def test_a_grasp_off_the_demo_like_a_transfer_still_lifts(lift, demo):
    # What transfer gets wrong (DESIGN.md section 6): the palm 1 cm back along the approach axis (palm +y, short of
    # the object) and every closing joint 0.2 rad flatter than the demo's. Closing to the grasp joints never reaches
    # the cylinder (the first controller dropped it); closing to contact does. The same offset lifts horse_back and
    # nail_hammer too (docs/lift_test.md).
    g = demo.grasp
    off = Grasp(g.position + 0.01 * g.rotation[:, 1], g.rotation, g.joints - 0.2 * CLOSE_DIRECTION)
    result = lift.run(off)
    assert result.outcome == "success", result.reason
    m = result.measures
    assert "th" in m["fingers_touching"] and len(m["fingers_touching"]) >= 3  # thumb against fingers
    assert m["closed_flexion_mean_rad"] > m["grasp_flexion_mean_rad"] + 0.1  # closed past the (flat) grasp angles
    assert m["max_target_speed_m_s"] < 1.0


def test_a_grasp_that_sweeps_into_the_object_is_knocked_over(lift):
    # palm 30 cm up and facing +x, straight fingers hanging down into the cylinder's upper half: the approach
    # (10 cm along +x) sweeps them through it and tips it over before any finger closes
    c = next(o.pos for o in lift.scene.objects if o.model.name == "cylinder")  # at rest (not where a test left it)
    facing_x = np.column_stack([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    result = lift.run(Grasp(np.array([c[0], c[1], 0.30]), facing_x, np.zeros(22)))
    assert "knocked_over" in OUTCOMES
    assert result.outcome == "knocked_over", result.reason
    m = result.measures
    assert m["knocked_before_close"] and m["approach_hand_touched_target"]
    assert m["approach_tilt_deg"] > lift.lift_cfg.knocked_tilt_deg
    assert m["penetration_m"] < lift.lift_cfg.penetration_limit_m  # the palm started clear: not penetration


def test_a_grasp_that_flings_the_toy_off_the_table_is_launched():
    # NAF's executed grasp of the sanity experiment, monkey_right_arm onto the monkey alone, seed 6 (its record in
    # results/sanity/records/): the closing hand pinches the arm and the lift flings the toy 66 cm up and off the table
    position = np.array([-0.1398012638092041, 0.0194708313792944, 0.09698949009180069])
    rotation = np.array([[0.6727222384606321, -0.6047435228943477, 0.4262980898360339],
                         [0.27712509983661376, -0.3282795212564782, -0.90301397274027],
                         [0.686036783941695, 0.7256154818090312, -0.05325132522280052]])
    joints = np.array([0.27897343039512634, 0.9807373881340027, 0.7775247097015381, 0.880648136138916,
                       0.25289252400398254, 0.7049194574356079, 0.4904692471027374, 0.3892279863357544,
                       -0.01495206356048584, 1.1128567457199097, 0.7782911062240601, 0.44705143570899963,
                       0.6445903778076172, -0.11100572347640991, 1.229910969734192, 0.9894155263900757,
                       0.7641848921775818, 0.06631660461425781, 0.2197549045085907, 0.12901248037815094,
                       0.09329867362976074, -0.3080352544784546])
    test = LiftTest(scene_for("monkey", 6), "monkey", ["right_arm"], BenchConfig())
    result = test.run(Grasp(position, rotation, joints))
    lc = test.lift_cfg
    assert result.outcome == "launched", result.reason
    m = result.measures
    assert m["peak_height_gain_m"] > lc.lift_height_m + lc.launch_margin_m  # flung above the hand
    assert m["height_gain_m"] < -lc.launch_margin_m  # and off the table
    assert not result.success and not m["knocked_before_close"]


def test_grip_bound_keeps_every_finger_servo_near_its_joint(lift, demo):
    d = lift.world.data
    assert lift.pose_kinematically(demo.grasp)
    q = lift.index.hand_qpos(d)
    lift.index.set_targets(d, hand_qpos=q + 1.0, hand_max_error_rad=0.3)
    from naf_bench.hand.constants import ACTUATED_JOINTS, HAND_JOINTS

    angle = q[[HAND_JOINTS.index(j) for j in ACTUATED_JOINTS]]
    assert np.all(d.ctrl[lift.index.hand_actuator_ids] <= angle + 0.3 + 1e-12)
    lift.index.set_targets(d, hand_qpos=q + 1.0)  # unbounded: the targets are the (clipped) 1 rad offsets
    assert np.any(d.ctrl[lift.index.hand_actuator_ids] > angle + 0.5)


def test_pose_out_of_reach_is_unreachable(lift, demo):
    far = Grasp(np.array([1.8, 0.0, 0.3]), demo.grasp.rotation, demo.grasp.joints)
    result = lift.run(far)
    assert result.outcome == "unreachable" and "reach" in result.reason


def test_physics_blow_up_is_an_outcome_not_a_crash(demo):
    # absurdly stiff finger servos diverge at once: the trial must end as sim_error
    from naf_bench.config import apply_overrides

    cfg = apply_overrides(BenchConfig(), ["robot.hand_kp_scale=1e9", "robot.hand_forcerange_scale=1e9"])
    result = LiftTest(scene_for(demo.task, demo.seed), demo.target, demo.target_parts, cfg).run(demo.grasp)
    assert result.outcome in OUTCOMES
    assert result.outcome == "sim_error" and "diverged" in result.reason, result.reason


def test_bad_grasp_and_target_input_raise_clear_errors(demo):
    from naf_bench.errors import NafBenchError

    with pytest.raises(NafBenchError, match="joints"):
        Grasp(np.zeros(3), np.eye(3), np.zeros(5))
    with pytest.raises(NafBenchError, match="no object 'unicorn'"):
        LiftTest(scene_for(demo.task, demo.seed), "unicorn", ["body"], BenchConfig())
    with pytest.raises(NafBenchError, match="target parts"):
        LiftTest(scene_for(demo.task, demo.seed), "cylinder", ["wing"], BenchConfig())


def test_semantic_success_needs_more_than_half_of_the_hand_contacts_on_the_target_parts():
    from naf_bench.lift.measure import counts_by_part, majority_on_parts, part_ids
    from naf_bench.objects.parts import PART_NAMES, part_id

    counts = np.zeros(len(PART_NAMES), dtype=np.int64)
    assert majority_on_parts(counts, part_ids(["back"], "parts")) == (0, 0, False)
    counts[part_id("back")], counts[part_id("head")] = 5, 5
    assert majority_on_parts(counts, part_ids(["back"], "parts")) == (5, 10, False)  # half is not most
    counts[part_id("back")] = 6
    assert majority_on_parts(counts, part_ids(["back"], "parts")) == (6, 11, True)
    assert majority_on_parts(counts, part_ids(["head", "back"], "parts")) == (11, 11, True)
    assert counts_by_part(counts) == {"back": 6, "head": 5}


def test_lift_cli_prints_the_record_and_writes_mcap(tmp_path, capsys):
    import json

    from naf_bench.cli import main
    from naf_bench.eval.recording import read_channels

    path = tmp_path / "trial.mcap"
    assert main(["lift", "--demo", "primitives_cylinder", "--record", str(path)]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["outcome"] == "success"
    counts = read_channels(path)
    assert counts["/cloud"] == 1 and counts["/joint_states"] > 100 and counts["/tf"] == counts["/joint_states"]
    assert path.with_suffix(".png").stat().st_size > 10000  # the picture of the final grasp
    assert main(["lift", "--demo", "no_such_demo"]) == 2


def _demo_names():
    return [d.name for d in load_experiments().demos]


@pytest.mark.parametrize("name", _demo_names())
def test_every_committed_demo_lifts_in_its_own_scene(name):
    result = replay_demo(name, BenchConfig())
    assert result.outcome == "success", result.reason


@pytest.mark.parametrize("name", sorted({row.demo for row in load_experiments().rows}))
def test_every_table_demo_meets_its_palm_tilt_limit_and_the_robustness_bar(name):
    # the limit is the demo's own (experiments/paper.toml) and the record says it was made under it
    demo = load_demo(name)
    spec = load_experiments().demo(name)
    limit = demo_synthesis_config(spec, BenchConfig()).max_palm_tilt_deg
    tilt = palm_tilt_deg(demo.grasp.rotation)
    assert tilt <= limit + 0.5, f"palm {tilt:.1f} deg from straight down, limit {limit}"
    # a top grasp (the paper's), or a demo whose [[demo]] entry states the limit it was made under (the exception)
    assert tilt <= 30.5 or "max_palm_tilt_deg" in spec.synthesis, f"palm {tilt:.1f} deg from straight down, no limit stated"
    by_kind = demo.data["robustness"]["by_kind"]  # palm moved 1 cm, palm turned 5 deg: each must keep 80% of lifts
    assert set(by_kind) == {"position", "rotation"}
    assert all(k["successes"] >= 0.8 * k["trials"] and k["trials"] >= 20 for k in by_kind.values()), by_kind
    assert demo.data["synthesis"].get("settings", {}).get("max_palm_tilt_deg", 180.0) == limit
