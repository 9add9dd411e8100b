"""Scene and robot export as standalone MJCF (naf_bench.scene.export, `naf-bench export`)."""

import mujoco
import numpy as np
import pytest

from naf_bench.cli import main
from naf_bench.config import BenchConfig
from naf_bench.robot.model import robot_attacher
from naf_bench.scene.tasks import scene_for
from naf_bench.scene.world import build_world


def test_exported_scene_loads_alone_with_the_bodies_joints_and_rest_poses_of_the_in_memory_world(tmp_path):
    assert main(["export", "--task", "primitives", "--seed", "0", "--out", str(tmp_path / "x")]) == 0
    exported = mujoco.MjModel.from_xml_path(str(tmp_path / "x" / "scene.xml"))
    cfg = BenchConfig()
    world = build_world(scene_for("primitives", 0, cfg.world), cfg.world, cfg.camera, robot_attacher(cfg.robot))
    live = world.model
    for count in ("nbody", "njnt", "ngeom", "nmesh", "ncam", "nu"):
        assert getattr(exported, count) == getattr(live, count), count
    assert [exported.body(i).name for i in range(exported.nbody)] == [live.body(i).name for i in range(live.nbody)]
    np.testing.assert_allclose(exported.qpos0, live.qpos0, atol=1e-6)  # the settled objects' rest poses


def test_exported_robot_alone_loads_with_the_arm_and_hand_hinges(tmp_path):
    assert main(["export", "--robot-only", "--out", str(tmp_path / "r")]) == 0
    robot = mujoco.MjModel.from_xml_path(str(tmp_path / "r" / "robot.xml"))
    hinges = int(np.sum(robot.jnt_type == mujoco.mjtJoint.mjJNT_HINGE))
    assert hinges == 28  # 6 arm joints + the hand's 22 (its two wrist joints are locked, as in every trial)
    assert robot.nmesh == 12 and (tmp_path / "r" / "meshes" / "palm.stl").is_file()


def test_exported_robot_with_a_free_wrist_has_30_hinges(tmp_path):
    assert main(["export", "--robot-only", "--free-wrist", "--out", str(tmp_path / "r")]) == 0
    robot = mujoco.MjModel.from_xml_path(str(tmp_path / "r" / "robot.xml"))
    assert int(np.sum(robot.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)) == 30


@pytest.mark.parametrize("args", [["--out", "X"], ["--task", "primitives", "--robot-only", "--out", "X"],
                                  ["--task", "no_such_task", "--out", "X"], ["--task", "primitives", "--free-wrist", "--out", "X"],
                                  ["--grasp", "no_such_record.json", "--out", "X"]],
                         ids=["neither", "both", "unknown-task", "free-wrist-on-a-scene", "missing-record"])
def test_export_refuses_bad_input_with_status_2_and_writes_nothing(tmp_path, args):
    args = [str(tmp_path / "X") if a == "X" else a for a in args]
    assert main(["export", *args]) == 2
    assert not (tmp_path / "X" / "scene.xml").exists()


def test_exported_grasp_keyframe_puts_the_palm_at_the_recorded_grasp(tmp_path):
    import json

    from naf_bench.hand.constants import HAND_ROOT_BODY
    from naf_bench.paths import PROJECT_ROOT

    record = PROJECT_ROOT / "results" / "records" / "scene__monkey_back-to-monkey_in_context" / "oracle" / "seed_000.json"
    assert main(["export", "--grasp", str(record), "--out", str(tmp_path / "g")]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "g" / "scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("exported").id)
    mujoco.mj_forward(model, data)
    grasp = json.loads(record.read_text())["grasp"]
    np.testing.assert_allclose(data.body(HAND_ROOT_BODY).xpos, grasp["position"], atol=2e-3)


def test_committed_robot_compiles_alone_and_matches_what_the_export_command_builds_now(tmp_path):
    from naf_bench.scene.export import COMMITTED_ROBOT, LICENCE_NAME, MESH_FOLDER

    committed = mujoco.MjModel.from_xml_path(str(COMMITTED_ROBOT))
    assert int(np.sum(committed.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)) >= 30
    # the documented command (naf_bench.scene.export), into a fresh folder
    assert main(["export", "--robot-only", "--free-wrist", "--out", str(tmp_path / "now")]) == 0
    now = mujoco.MjModel.from_xml_path(str(tmp_path / "now" / COMMITTED_ROBOT.name))
    for count in ("nbody", "njnt", "ngeom", "nmesh", "nu"):
        assert getattr(committed, count) == getattr(now, count), count
    for kind, n in (("body", now.nbody), ("joint", now.njnt), ("geom", now.ngeom), ("mesh", now.nmesh)):
        assert [getattr(committed, kind)(i).name for i in range(n)] == [getattr(now, kind)(i).name for i in range(n)], kind
    np.testing.assert_allclose(committed.body_pos, now.body_pos, atol=1e-9)
    np.testing.assert_allclose(committed.jnt_range, now.jnt_range, atol=1e-9)
    np.testing.assert_allclose(committed.mesh_vert, now.mesh_vert, atol=1e-6)
    assert (COMMITTED_ROBOT.parent / MESH_FOLDER / LICENCE_NAME).is_file()  # the meshes' licence notice travels with them
    meshes = sum(p.stat().st_size for p in (COMMITTED_ROBOT.parent / MESH_FOLDER).iterdir())
    assert meshes < 3_000_000  # a few MB at most in the repository


def test_export_copies_the_licence_notice_of_the_hand_meshes(tmp_path):
    from naf_bench.hand.mjcf import gymnasium_assets_dir
    from naf_bench.scene.export import LICENCE_NAME, MESH_FOLDER

    assert main(["export", "--robot-only", "--out", str(tmp_path / "r")]) == 0
    copied = tmp_path / "r" / MESH_FOLDER / LICENCE_NAME
    assert copied.read_bytes() == (gymnasium_assets_dir() / LICENCE_NAME).read_bytes()
