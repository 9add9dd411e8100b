"""The Gymnasium environment: the env checker, determinism, bad input, and a scripted lift judged in physics."""

import importlib
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from naf_bench.config import BenchConfig, apply_overrides
from naf_bench.envs import lift_env as gym_env
from naf_bench.envs.lift_env import ENV_ID, OBS_SIZE, LiftEnv
from naf_bench.errors import NafBenchError
from naf_bench.eval.demos import load_demo
from naf_bench.robot.arm_ik import HOME_ARM_QPOS, ArmIK


def test_env_is_registered_once_and_passes_the_gymnasium_checker():
    importlib.reload(gym_env)  # a second registration attempt must be a no-op, not an error
    assert ENV_ID in gymnasium.registry
    env = gymnasium.make(ENV_ID, render_mode="rgb_array", render_width_px=160, render_height_px=120)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    frame = env.unwrapped.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


@pytest.mark.parametrize("task", ["primitives", "nail_hammer"])
def test_same_seed_gives_the_same_first_observation(task):
    obs_a, info_a = LiftEnv(task=task).reset(seed=3)
    obs_b, info_b = LiftEnv(task=task).reset(seed=3)
    obs_c, _ = LiftEnv(task=task).reset(seed=4)
    assert obs_a.shape == (OBS_SIZE,) and np.array_equal(obs_a, obs_b)
    assert info_a == info_b and info_a["scene_seed"] == 3
    assert not np.allclose(obs_a[-13:-6], obs_c[-13:-6])  # another seed puts the target elsewhere
    # the arm starts at home, the target rests on the table (or its box) untouched
    assert np.allclose(obs_a[:6], HOME_ARM_QPOS, atol=0.01)
    assert info_a["height_gain_m"] == 0.0 and not info_a["target_in_hand"]


def test_task_target_parts_are_the_default():
    env = LiftEnv(task="nail_hammer")
    env.reset(seed=0)
    assert env.target == "nail_hammer" and env.target_parts == ("handle",)


def test_bad_input_raises_clear_errors():
    with pytest.raises(NafBenchError, match="primitives"):  # the message lists the valid tasks
        LiftEnv(task="no_such_task")
    with pytest.raises(NafBenchError, match="target_parts"):
        LiftEnv(target_parts=["wing"])
    with pytest.raises(NafBenchError, match="whole multiple"):
        LiftEnv(control_dt_s=0.003)
    with pytest.raises(NafBenchError, match="render_mode"):
        LiftEnv(render_mode="human")
    with pytest.raises(NafBenchError, match="no object 'teapot'"):
        LiftEnv(target="teapot").reset(seed=0)
    env = LiftEnv()
    with pytest.raises(NafBenchError, match="reset"):
        env.step(np.zeros(28))
    with pytest.raises(NafBenchError, match="allowed: arm_qpos, hand_qpos"):
        env.reset(seed=0, options={"speed": 1})
    env.reset(seed=0)
    with pytest.raises(NafBenchError, match="28 finite"):
        env.step(np.zeros(27))
    with pytest.raises(NafBenchError, match="28 finite"):
        env.step(np.full(28, np.nan))


def test_actions_are_joint_targets_the_robot_reaches():
    env = LiftEnv()
    env.reset(seed=0)
    arm = HOME_ARM_QPOS + np.array([0.2, -0.1, 0.1, 0.0, 0.0, 0.3])
    hand = np.zeros(22)
    hand[1] = 0.8  # FFJ2: the first finger's proximal flexion
    action = env.action_from_targets(arm, hand)
    arm_back, hand_back = env.targets_from_action(action)
    assert np.allclose(arm_back, arm, atol=1e-5) and np.allclose(hand_back, hand, atol=1e-5)
    assert np.allclose(env.targets_from_action(-np.ones(28))[0], env.joint_low[:6])
    assert np.allclose(env.targets_from_action(np.ones(28))[1], env.joint_high[6:])
    for _ in range(40):  # 0.8 s
        obs, *_ = env.step(action)
    assert np.abs(obs[:6] - arm).max() < 0.01
    assert abs(obs[6 + 1] - 0.8) < 0.05


def test_episode_is_truncated_at_the_time_limit():
    env = LiftEnv(episode_s=0.1)
    env.reset(seed=0)
    hold = env.action_from_targets(HOME_ARM_QPOS, np.zeros(22))
    flags = [env.step(hold)[2:4] for _ in range(5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_physics_blow_up_ends_the_episode_not_the_program():
    # absurdly stiff finger servos diverge: the env reports sim_error instead of raising
    cfg = apply_overrides(BenchConfig(), ["robot.hand_kp_scale=1e9", "robot.hand_forcerange_scale=1e9"])
    env = LiftEnv(cfg=cfg, settle_s=0.0)
    obs0, info = env.reset(seed=0)
    assert not info["sim_error"]
    action = env.action_from_targets(HOME_ARM_QPOS, np.full(22, 0.5))
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated:
            break
    assert terminated and info["sim_error"] and not truncated and reward == 0.0
    assert obs in env.observation_space and np.all(np.isfinite(obs))
    # a blow-up while settling at reset is reported by the first step
    settled = LiftEnv(cfg=cfg)
    _, info = settled.reset(seed=0)
    assert info["sim_error"]
    _, _, terminated, _, info = settled.step(action)
    assert terminated and info["sim_error"]


# -- a scripted lift of the committed demo grasp, judged by the env's info ----------------------


@pytest.fixture(scope="module")
def demo():
    return load_demo("primitives_cylinder")


def _scripted_lift(env: LiftEnv, demo, cfg: BenchConfig) -> list:
    """Home -> above the pre-grasp -> pre-grasp -> grasp -> close -> squeeze -> lift -> hold, as joint-target actions.

    The waypoints are the lift test's (IK of the demo's palm pose), plus one 15 cm above the pre-grasp so that the
    joint-space move from home does not sweep the hand through the objects.
    """
    env.reset(seed=demo.seed)
    ik = ArmIK(env.world.model, cfg.robot)
    g, lc = demo.grasp, cfg.lift
    q_pre = (1 - lc.open_fraction) * g.joints
    q_squeeze = 2 * g.joints - q_pre
    pre = g.pregrasp_position(lc.pregrasp_offset_m)
    solutions = [ik.solve(pre + np.array([0.0, 0.0, 0.15]), g.rotation, q_pre), ik.solve(pre, g.rotation, q_pre),
                 ik.solve(g.position, g.rotation, g.joints),
                 ik.solve(g.position + np.array([0.0, 0.0, lc.lift_height_m]), g.rotation, g.joints)]
    assert all(s.ok for s in solutions), [s.reason for s in solutions]
    above, at_pre, at_grasp, at_lift = (s.arm_qpos for s in solutions)
    open_hand = np.zeros(22)
    phases = [(HOME_ARM_QPOS, above, open_hand, q_pre, 1.5), (above, at_pre, q_pre, q_pre, 1.0),
              (at_pre, at_grasp, q_pre, q_pre, lc.approach_time_s), (at_grasp, at_grasp, q_pre, g.joints, lc.close_time_s),
              (at_grasp, at_grasp, g.joints, q_squeeze, lc.squeeze_time_s), (at_grasp, at_lift, q_squeeze, q_squeeze, lc.lift_time_s),
              (at_lift, at_lift, q_squeeze, q_squeeze, lc.hold_time_s)]
    steps = []
    for arm0, arm1, hand0, hand1, duration in phases:
        n = int(round(duration / env.control_dt_s))
        for k in range(1, n + 1):
            s = 0.5 - 0.5 * np.cos(np.pi * k / n)
            step = env.step(env.action_from_targets((1 - s) * arm0 + s * arm1, (1 - s) * hand0 + s * hand1))
            steps.append(step)
            if step[2] or step[3]:
                return steps
    return steps


def test_scripted_demo_grasp_lifts_the_target_and_info_says_so(demo):
    cfg = BenchConfig()
    env = LiftEnv(task=demo.task, target=demo.target, target_parts=demo.target_parts, cfg=cfg)
    steps = _scripted_lift(env, demo, cfg)
    obs, reward, terminated, truncated, info = steps[-1]
    assert terminated and not truncated and not info["sim_error"]
    assert info["lift_success"] and info["lift_held_s"] >= 1.0 - 1e-9
    assert info["height_gain_m"] >= cfg.lift.success_height_m
    assert info["target_in_hand"] and not info["target_on_table"]
    assert info["hold_drift_m"] < cfg.lift.max_drift_m
    assert info["semantic_success"] and info["on_target_part_fraction"] > 0.5 and info["contacts_by_part"]["body"] > 0
    assert reward == 1.0
    assert obs[-11] > 0.15  # the target's height in the observation (z of its position)
    # before the hand touched it the target sat on the table and earned nothing
    first = steps[0][4]
    assert first["target_on_table"] and not first["lift_success"] and steps[0][1] == 0.0


def test_the_same_script_judged_for_another_target_is_no_success(demo):
    # the hand lifts the cylinder; judged for the sphere beside it, nothing succeeds and the episode runs out
    cfg = BenchConfig()
    env = LiftEnv(task=demo.task, target="sphere", target_parts=["body"], cfg=cfg, episode_s=7.0)
    steps = _scripted_lift(env, demo, cfg)
    assert steps[-1][3] and not steps[-1][2]
    assert not any(step[4]["lift_success"] for step in steps)
    assert all(step[1] == 0.0 for step in steps)
    assert steps[-1][4]["target_on_table"] and abs(steps[-1][4]["height_gain_m"]) < 0.02
