"""The UR10e + Shadow Hand composition: compiles with any scene, published kinematics, actuation, coupling."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from naf_bench.config import BenchConfig, CameraConfig, WorldConfig, apply_overrides
from naf_bench.errors import NafBenchError
from naf_bench.hand import constants as C
from naf_bench.hand.mjcf import hand_joint_ranges, hand_xml
from naf_bench.robot.model import (
    ARM_ACTUATORS,
    ARM_BASE_BODY,
    ARM_JOINTS,
    FLANGE_SITE,
    UR10E_DH,
    UR10E_XML,
    RobotConfig,
    RobotIndex,
    coupled_hand_joints,
    hand_ctrl_from_joints,
    robot_attacher,
)
from naf_bench.scene.tasks import PrimitivesTask
from naf_bench.scene.world import Scene, build_spec, build_world

UR10E_MASSES_KG = (7.369, 13.051, 3.989, 2.1, 1.98, 0.615)
"""Published UR10e link masses."""


def _dh_flange(q: np.ndarray) -> np.ndarray:
    """Flange pose in the base frame by the published standard DH parameters (written out independently)."""
    t = np.eye(4)
    for k in range(6):
        ct, st = math.cos(q[k]), math.sin(q[k])
        ca, sa = math.cos(UR10E_DH["alpha"][k]), math.sin(UR10E_DH["alpha"][k])
        a, d = UR10E_DH["a"][k], UR10E_DH["d"][k]
        t = t @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]])
    return t


@pytest.fixture(scope="module")
def empty_world():
    world = build_world(Scene("empty", ()), WorldConfig(), CameraConfig(), robot_attacher())
    return world


def test_published_dh_parameters_are_the_ur10e():
    assert UR10E_DH["d"] == (0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655)
    assert UR10E_DH["a"] == (0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "q",
    [
        (0, 0, 0, 0, 0, 0),
        (0, -math.pi / 2, 0, -math.pi / 2, 0, 0),
        (0.5, -1.2, 1.9, -2.2, -1.5708, 0.3),
        (-2.0, -0.4, -2.5, 1.0, 2.5, -3.0),
        (3.0, -2.8, 1.0, 4.0, -5.0, 6.0),
    ],
    ids=["zero", "upright", "over-table", "elbow-down", "wrapped"],
)
def test_flange_matches_published_forward_kinematics(q):
    model = mujoco.MjModel.from_xml_path(str(UR10E_XML))
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    ref = _dh_flange(np.asarray(q, dtype=np.float64))
    site = data.site("flange")
    assert np.linalg.norm(site.xpos - ref[:3, 3]) < 1e-3
    assert np.abs(site.xmat.reshape(3, 3) - ref[:3, :3]).max() < 1e-6


def test_arm_masses_and_limits_are_published_values():
    model = mujoco.MjModel.from_xml_path(str(UR10E_XML))
    links = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    assert np.allclose([model.body(b).mass[0] for b in links], UR10E_MASSES_KG)
    for name in ARM_JOINTS:
        lo, hi = model.joint(name.split("/", 1)[1]).range
        limit = math.pi if name.endswith("elbow_joint") else 2 * math.pi
        assert lo == pytest.approx(-limit) and hi == pytest.approx(limit)


@pytest.mark.parametrize("scene", ["empty", "primitives"])
def test_robot_compiles_with_a_scene(scene):
    cfg = BenchConfig()
    # the primitives task's scene, built by its class directly (the registry also reads task files and assets)
    task = PrimitivesTask(name="primitives", description="box, sphere and cylinder")
    sc = Scene("empty", ()) if scene == "empty" else task.sample_scene(np.random.default_rng(0))
    world = build_world(sc, cfg.world, cfg.camera, robot_attacher(cfg.robot))
    model = world.model
    index = RobotIndex.from_model(model)
    assert len(index.arm_qpos_adr) == 6 and len(index.hand_qpos_adr) == 22
    assert len(index.arm_actuator_ids) == 6 and len(index.hand_actuator_ids) == 18
    for name in C.WRIST_JOINTS:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) < 0  # locked: removed
    base = model.body(ARM_BASE_BODY).id
    assert np.allclose(world.data.xpos[base], [cfg.robot.base_x_m, cfg.robot.base_y_m, cfg.robot.base_z_m])
    # the scene's objects are still there and the robot is welded to nothing but its pedestal
    for placed in sc.objects:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, placed.model.name) >= 0
    assert (world.geom_object_id[model.geom_bodyid == index.hand_root_body_id] == -1).all()
    world.step(10)


def test_hand_on_the_arm_keeps_the_package_physics(empty_world):
    """Every hand joint, geom, tendon and (unscaled) actuator parameter as in gymnasium-robotics' MJCF."""
    model = empty_world.model
    ref = mujoco.MjModel.from_xml_string(hand_xml())
    for name in C.HAND_JOINTS:
        j, r = model.joint(name), ref.joint(name)
        assert np.allclose(j.range, r.range) and np.allclose(model.dof_damping[j.dofadr], ref.dof_damping[r.dofadr])
        assert np.allclose(model.dof_armature[j.dofadr], ref.dof_armature[r.dofadr])
    for g in range(ref.ngeom):
        name = ref.geom(g).name
        if not name:
            continue
        mine = model.geom(name).id
        for attr in ("geom_friction", "geom_condim", "geom_contype", "geom_conaffinity", "geom_size", "geom_margin"):
            assert np.allclose(getattr(model, attr)[mine], getattr(ref, attr)[g]), (name, attr)
    for t in range(ref.ntendon):
        name = ref.tendon(t).name
        if name.startswith("robot0:T_WRJ"):
            continue
        assert np.allclose(model.tendon_range[model.tendon(name).id], ref.tendon_range[t])
    scale = RobotConfig().hand_kp_scale
    for name in C.HAND_ACTUATORS:
        a, r = model.actuator(name), ref.actuator(name)
        assert a.gainprm[0] == pytest.approx(scale * r.gainprm[0]) and a.biasprm[1] == pytest.approx(-scale * r.gainprm[0])
        assert np.allclose(a.ctrlrange, r.ctrlrange)
    # hand collision geoms touch objects (conaffinity 1), not each other except through the contact pairs
    c = model.geom("robot0:C_ffdistal").id
    assert model.geom_contype[c] == 1 and model.geom_conaffinity[c] == 0
    assert model.npair == ref.npair


def test_arm_actuators_are_stiff_position_servos(empty_world):
    model = empty_world.model
    cfg = RobotConfig()
    for name, joint in zip(ARM_ACTUATORS, ARM_JOINTS):
        a = model.actuator(name)
        kp = cfg.arm_kp_shoulder_nm_per_rad if ARM_ACTUATORS.index(name) < 3 else cfg.arm_kp_wrist_nm_per_rad
        assert a.gainprm[0] == kp and a.biasprm[1] == -kp and a.biasprm[2] < 0  # kp and damping
        assert model.actuator_trnid[a.id, 0] == model.joint(joint).id
    assert all(model.body_gravcomp[b] == 1.0 for b in range(model.nbody) if model.body_rootid[b] == model.body(ARM_BASE_BODY).id)


def test_hand_root_is_rigid_on_the_flange(empty_world):
    """The palm's pose relative to the flange does not change with the arm or finger joints (wrist locked)."""
    model, data = empty_world.model, mujoco.MjData(empty_world.model)
    index = RobotIndex.from_model(model)
    rng = np.random.default_rng(0)
    rel = []
    for _ in range(5):
        index.set_joints(data, rng.uniform(-3, 3, 6), rng.uniform(hand_joint_ranges()[:, 0], hand_joint_ranges()[:, 1]))
        mujoco.mj_kinematics(model, data)
        r_f = data.site(FLANGE_SITE).xmat.reshape(3, 3)
        pos, rot = index.hand_root_pose(data)
        rel.append(np.concatenate([r_f.T @ (pos - data.site(FLANGE_SITE).xpos), (r_f.T @ rot).ravel()]))
    assert np.abs(np.array(rel) - rel[0]).max() < 1e-12


def test_arm_holds_and_tracks_its_targets(empty_world):
    """Gravity on, 1 s at rest then a 1 s move: the arm ends within 1e-3 rad of its targets, the palm within 1 mm."""
    from naf_bench.robot.arm_ik import HOME_ARM_QPOS, REACH_FORWARD_ARM_QPOS

    model = empty_world.model
    data = mujoco.MjData(model)
    index = RobotIndex.from_model(model)
    index.set_joints(data, HOME_ARM_QPOS, np.zeros(22))
    index.set_targets(data, HOME_ARM_QPOS, np.zeros(22))
    mujoco.mj_forward(model, data)
    start, _ = index.hand_root_pose(data)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert np.linalg.norm(index.hand_root_pose(data)[0] - start) < 1e-3
    steps = 500
    for k in range(steps):
        a = (k + 1) / steps
        index.set_targets(data, (1 - a) * HOME_ARM_QPOS + a * REACH_FORWARD_ARM_QPOS, None)
        mujoco.mj_step(model, data)
    for _ in range(250):
        mujoco.mj_step(model, data)
    assert np.abs(index.arm_qpos(data) - REACH_FORWARD_ARM_QPOS).max() < 1e-3


def test_fingers_reach_their_targets_and_j0_follows_the_tendon(empty_world):
    from naf_bench.robot.arm_ik import HOME_ARM_QPOS

    model = empty_world.model
    data = mujoco.MjData(model)
    index = RobotIndex.from_model(model)
    goal = coupled_hand_joints(hand_joint_ranges()[:, 0] + 0.4 * np.ptp(hand_joint_ranges(), axis=1))
    index.set_joints(data, HOME_ARM_QPOS, np.zeros(22))
    index.set_targets(data, HOME_ARM_QPOS, goal)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    q = index.hand_qpos(data)
    actuated = [C.HAND_JOINTS.index(j) for j in C.ACTUATED_JOINTS]
    assert np.abs(q[actuated] - goal[actuated]).max() < 0.05
    for j1, j0 in C.COUPLED_JOINTS:
        a, b = q[C.HAND_JOINTS.index(j1)], q[C.HAND_JOINTS.index(j0)]
        assert abs(C.COUPLING_COEF_J0 * b - C.COUPLING_COEF_J1 * a) <= C.COUPLING_SLACK_M + 1e-4


def test_coupled_targets_keep_the_flexion_tendon_length():
    rng = np.random.default_rng(2)
    q = rng.uniform(hand_joint_ranges()[:, 0], hand_joint_ranges()[:, 1], size=(50, 22))
    ctrl = hand_ctrl_from_joints(q)
    assert ctrl.shape == (50, 18)
    for j1, j0 in C.COUPLED_JOINTS:
        k = C.ACTUATED_JOINTS.index(j1)
        length = C.COUPLING_COEF_J0 * q[:, C.HAND_JOINTS.index(j0)] + C.COUPLING_COEF_J1 * q[:, C.HAND_JOINTS.index(j1)]
        on_line = 2 * C.COUPLING_COEF_J1 * ctrl[:, k]  # c0 J0 + c1 J1 with J0 = (c1 / c0) J1
        assert np.allclose(on_line, length)
    # uncoupled joints pass through; a pair already on the coupling line keeps its J1
    for k, name in enumerate(C.ACTUATED_JOINTS):
        if name not in dict(C.COUPLED_JOINTS):
            assert np.allclose(ctrl[:, k], q[:, C.HAND_JOINTS.index(name)])
    line = np.zeros(22)
    line[C.HAND_JOINTS.index("robot0:FFJ1")] = 0.8
    line[C.HAND_JOINTS.index("robot0:FFJ0")] = 0.8 * C.COUPLING_COEF_J1 / C.COUPLING_COEF_J0
    assert hand_ctrl_from_joints(line)[C.ACTUATED_JOINTS.index("robot0:FFJ1")] == pytest.approx(0.8)
    with pytest.raises(NafBenchError, match="22 entries"):
        hand_ctrl_from_joints(np.zeros(20))


def test_coupled_hand_joints_are_a_state_the_tendons_accept():
    q = coupled_hand_joints(np.full(22, 3.0))
    ranges = hand_joint_ranges()
    assert np.all(q >= ranges[:, 0] - 1e-12) and np.all(q <= ranges[:, 1] + 1e-12)
    for j1, j0 in C.COUPLED_JOINTS:
        gap = C.COUPLING_COEF_J0 * q[C.HAND_JOINTS.index(j0)] - C.COUPLING_COEF_J1 * q[C.HAND_JOINTS.index(j1)]
        assert abs(gap) <= C.COUPLING_SLACK_M + 1e-12


def test_robot_config_is_in_bench_config_and_validated():
    cfg = apply_overrides(BenchConfig(), ["robot.base_x_m=-0.8", "hand.n_query_points=300"])
    assert cfg.robot.base_x_m == -0.8 and cfg.hand.n_query_points == 300
    spec = build_spec(Scene("empty", ()), WorldConfig(), CameraConfig())
    with pytest.raises(NafBenchError, match="hand_kp_scale"):
        robot_attacher(RobotConfig(hand_kp_scale=0.0))(spec)


def test_composition_is_deterministic():
    a = build_spec(Scene("empty", ()), WorldConfig(), CameraConfig(), robot_attacher()).compile()
    b = build_spec(Scene("empty", ()), WorldConfig(), CameraConfig(), robot_attacher()).compile()
    for attr in ("body_pos", "body_quat", "jnt_range", "geom_size", "actuator_gainprm", "actuator_biasprm", "body_mass"):
        assert np.array_equal(getattr(a, attr), getattr(b, attr))
