"""Arm IK: reachable poses solved to 1 mm / 1 degree, infeasible ones reported, same inputs same outputs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from naf_bench.config import CameraConfig, WorldConfig
from naf_bench.errors import NafBenchError
from naf_bench.hand import constants as C
from naf_bench.hand.mjcf import hand_joint_ranges
from naf_bench.hand.model import HandModel
from naf_bench.robot.arm_ik import HOME_ARM_QPOS, ArmIK
from naf_bench.robot.model import RobotIndex, robot_attacher
from naf_bench.scene.tasks import PrimitivesTask
from naf_bench.scene.world import build_world


def _frame(fingers, palm_normal) -> np.ndarray:
    """Palm rotation with +z along ``fingers`` and -y along ``palm_normal`` (world)."""
    z = np.asarray(fingers, dtype=np.float64)
    y = -np.asarray(palm_normal, dtype=np.float64)
    return np.stack([np.cross(y, z), y, z], axis=1)


PALM_DOWN = {"fingers +x": _frame([1, 0, 0], [0, 0, -1]), "fingers +y": _frame([0, 1, 0], [0, 0, -1]), "fingers -y": _frame([0, -1, 0], [0, 0, -1])}


@pytest.fixture(scope="module")
def world():
    scene = PrimitivesTask(name="primitives", description="").sample_scene(np.random.default_rng(0))
    return build_world(scene, WorldConfig(), CameraConfig(), robot_attacher())


@pytest.fixture(scope="module")
def ik(world) -> ArmIK:
    return ArmIK(world.model)


def _rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))


def test_home_is_collision_free_and_over_the_table(ik):
    assert ik.collisions(HOME_ARM_QPOS) == []
    pos, rot = ik.hand_root_pose(HOME_ARM_QPOS)
    assert abs(pos[0]) < 0.5 and abs(pos[1]) < 0.5 and pos[2] > 0.2


def test_random_reachable_poses_are_solved_to_1mm_and_1deg(ik):
    """Targets from FK of random in-limit, collision-free configurations with the palm over the table."""
    rng = np.random.default_rng(0)
    solved = 0
    while solved < 12:
        q = rng.uniform(-np.pi, np.pi, 6)
        pos, rot = ik.hand_root_pose(q)
        if not (abs(pos[0]) < 0.5 and abs(pos[1]) < 0.5 and 0.05 < pos[2] < 0.6) or ik.collisions(q):
            continue
        result = ik.solve(pos, rot)
        assert result.ok, result.reason
        got_pos, got_rot = ik.hand_root_pose(result.arm_qpos)  # MuJoCo's own FK, independent of the solver
        assert np.linalg.norm(got_pos - pos) < 1e-3
        assert np.degrees(_rotation_error(got_rot, rot)) < 1.0
        assert result.position_error_m < 1e-3 and np.degrees(result.rotation_error_rad) < 1.0
        lo, hi = ik.model.jnt_range[[ik.model.joint(n).id for n in ("ur10e/shoulder_pan_joint", "ur10e/elbow_joint")]].T
        assert lo[1] <= result.arm_qpos[2] <= hi[1]
        assert ik.collisions(result.arm_qpos) == []
        solved += 1


@pytest.mark.parametrize("orientation", list(PALM_DOWN), ids=list(PALM_DOWN))
@pytest.mark.parametrize("height_m", [0.10, 0.15, 0.25])
def test_palm_down_over_the_table_centre_is_reachable(ik, orientation, height_m):
    result = ik.solve([0.0, 0.0, height_m], PALM_DOWN[orientation])
    assert result.ok, result.reason


@pytest.mark.parametrize("xy", [(0.0, 0.0), (0.15, 0.15), (-0.15, -0.15), (0.2, -0.2)], ids=["centre", "far-left", "near-right", "far-right"])
def test_palm_facing_x_fingers_down_is_reachable(ik, xy):
    # the palm origin is the palm's base: with fingers hanging down the fingertips are 19 cm below it
    result = ik.solve([xy[0], xy[1], 0.25], _frame([0, 0, -1], [1, 0, 0]))
    assert result.ok, result.reason


def test_unreachable_pose_is_reported(ik):
    result = ik.solve([3.0, 0.0, 0.2], PALM_DOWN["fingers +x"])
    assert not result.ok and result.arm_qpos is None and "beyond reach" in result.reason


def test_pose_in_the_table_is_reported_as_a_collision(ik):
    # palm down 3 cm above the table: the 13.5 cm forearm and the palm would sink into it
    result = ik.solve([0.0, 0.0, 0.03], PALM_DOWN["fingers +x"])
    assert not result.ok and result.arm_qpos is None and "table" in result.reason


def test_closed_fingers_are_part_of_the_collision_check(ik):
    target = ([0.0, 0.0, 0.10], PALM_DOWN["fingers +x"])
    assert ik.solve(*target).ok
    pointing = np.zeros(22)
    for finger in ("FF", "MF", "RF", "LF"):
        pointing[C.HAND_JOINTS.index(f"robot0:{finger}J2")] = 1.5  # fingers bent 86 degrees at the knuckles: 10 cm down
    result = ik.solve(*target, hand_qpos=pointing)
    assert not result.ok and "table" in result.reason


def test_same_inputs_give_the_same_outputs(world, ik):
    target = ([0.05, -0.1, 0.2], PALM_DOWN["fingers +y"])
    a = ik.solve(*target)
    b = ik.solve(*target)
    c = ArmIK(world.model).solve(*target)
    assert a.ok and np.array_equal(a.arm_qpos, b.arm_qpos) and np.array_equal(a.arm_qpos, c.arm_qpos)


def test_quaternion_targets_and_bad_targets(ik):
    rot = PALM_DOWN["fingers +x"]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(9))
    assert np.array_equal(ik.solve([0, 0, 0.2], quat).arm_qpos, ik.solve([0, 0, 0.2], rot).arm_qpos)
    with pytest.raises(NafBenchError, match="rotation"):
        ik.solve([0, 0, 0.2], np.eye(3) * 2)
    with pytest.raises(NafBenchError, match="position"):
        ik.solve([0, 0], rot)
    with pytest.raises(NafBenchError, match="hand_qpos"):
        ik.solve([0, 0, 0.2], rot, hand_qpos=np.zeros(24))


def test_mujoco_hand_matches_the_torch_model_at_an_ik_solution(world, ik):
    """The lift test's path: torch root pose -> IK -> arm and finger joints in MuJoCo -> the same hand."""
    hand = HandModel(dtype=torch.float64)
    rng = np.random.default_rng(1)
    joints = rng.uniform(hand_joint_ranges()[:, 0], hand_joint_ranges()[:, 1])
    target_pos, target_rot = np.array([0.02, 0.05, 0.18]), PALM_DOWN["fingers -y"]
    result = ik.solve(target_pos, target_rot)
    assert result.ok, result.reason
    data = mujoco.MjData(world.model)
    index = RobotIndex.from_model(world.model)
    index.set_joints(data, result.arm_qpos, joints)
    mujoco.mj_kinematics(world.model, data)
    params = hand.pack(torch.tensor(target_pos[None]), torch.tensor(target_rot[None]), torch.tensor(joints[None]))
    params[:, 9:] = hand.raw_from_joint_values(torch.tensor(joints[None]), margin=1e-12)
    state = hand.forward(params)
    mj_pos = np.array([data.body(n).xpos for n in C.HAND_LINKS])
    # the IK lands the palm within its tolerance; relative to the palm every link agrees to 1e-5 m
    assert np.linalg.norm(mj_pos[0] - target_pos) < 1e-3
    palm_rot = data.body(C.HAND_ROOT_BODY).xmat.reshape(3, 3)
    torch_rel = (state.link_pos[0].numpy() - target_pos) @ target_rot
    mj_rel = (mj_pos - mj_pos[0]) @ palm_rot
    assert np.abs(torch_rel - mj_rel).max() < 1e-5
