"""MCAP recordings written with foxglove-sdk's typed messages (naf_bench.eval.recording), read back with the mcap
reader and the file's own protobuf schemas."""

import mujoco
import numpy as np
import pytest

from naf_bench.errors import NafBenchError
from naf_bench.eval.recording import TARGET_FRAME, TrialRecording, read_channels, read_messages, read_schemas

FOXGLOVE_SCHEMAS = {"/tf": "foxglove.FrameTransforms", "/joint_states": "foxglove.JointStates",
                    "/contacts": "foxglove.SceneUpdate", "/cloud": "foxglove.PointCloud",
                    "/contact_forces": "naf_bench.ContactForces"}


def _synthetic(n: int = 5) -> TrialRecording:
    rec = TrialRecording(joint_names=["a", "b"])
    rec.cloud_points = np.random.default_rng(0).random((50, 3))
    rec.cloud_colors = np.full((50, 3), 128)
    for i in range(n):
        rec.sample(i * 0.1, np.array([0.1 * i, -0.1 * i]), {"object": (np.array([0.0, 0.0, 0.01 * i]), np.array([1.0, 0, 0, 0]))},
                   np.array([[0.1, 0.2, 0.3]]), ["back"], np.array([2.0 + i]))
    return rec


def test_recording_round_trips_through_the_mcap_reader_with_foxglove_schemas(tmp_path):
    path = tmp_path / "trial.mcap"
    _synthetic().write(path)
    assert read_channels(path) == {"/cloud": 1, "/joint_states": 5, "/tf": 5, "/contacts": 5, "/contact_forces": 5}
    assert read_schemas(path) == FOXGLOVE_SCHEMAS  # no /scene: the recording was not attached to a world
    t_ns, last = read_messages(path, "/joint_states")[-1]
    assert t_ns == 400_000_000
    assert [j["name"] for j in last["joints"]] == ["a", "b"]
    np.testing.assert_allclose([j["position"] for j in last["joints"]], [0.4, -0.4])
    tf = read_messages(path, "/tf")[2][1]["transforms"]
    assert [t["child_frame_id"] for t in tf] == ["object"] and tf[0]["parent_frame_id"] == "world"
    assert tf[0]["translation"]["z"] == pytest.approx(0.02) and tf[0]["rotation"]["w"] == 1.0
    forces = read_messages(path, "/contact_forces")[3][1]
    assert forces == {"points": [[0.1, 0.2, 0.3]], "parts": ["back"], "normal_force": [5.0], "total_normal_force": 5.0}
    spheres = read_messages(path, "/contacts")[0][1]["entities"][0]["spheres"]
    assert len(spheres) == 1 and spheres[0]["pose"]["position"]["y"] == pytest.approx(0.2)


def test_recorded_cloud_decodes_to_the_points_and_colours(tmp_path):
    import base64

    rec = _synthetic(1)
    rec.write(tmp_path / "trial.mcap")
    (_, cloud), = read_messages(tmp_path / "trial.mcap", "/cloud")
    assert [f["name"] for f in cloud["fields"]] == ["x", "y", "z", "red", "green", "blue", "alpha"]
    packed = np.frombuffer(base64.b64decode(cloud["data"]), dtype=[("xyz", "<f4", 3), ("rgba", "u1", 4)])
    assert cloud["point_stride"] == 16 and len(packed) == 50
    np.testing.assert_array_equal(packed["xyz"], rec.cloud_points.astype(np.float32))
    assert (packed["rgba"] == [128, 128, 128, 255]).all()


def test_the_same_samples_write_the_same_bytes(tmp_path):
    _synthetic().write(tmp_path / "a.mcap")
    _synthetic().write(tmp_path / "b.mcap")
    other = _synthetic()
    other.joint_positions[-1][0] += 1e-3
    other.write(tmp_path / "c.mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()
    assert (tmp_path / "a.mcap").read_bytes() != (tmp_path / "c.mcap").read_bytes()


@pytest.fixture(scope="module")
def world():
    from naf_bench.config import BenchConfig
    from naf_bench.robot.model import robot_attacher
    from naf_bench.scene.tasks import scene_for
    from naf_bench.scene.world import build_world

    cfg = BenchConfig()
    return build_world(scene_for("primitives", 0, cfg.world), cfg.world, cfg.camera, robot_attacher(cfg.robot))


def _table_contacts(world, body: str):
    """Points of the world's contacts of ``body``'s geoms (the settled objects rest on the table)."""
    m, d = world.model, world.data
    ids = [i for i in range(d.ncon) if m.body(m.geom_bodyid[d.contact[i].geom1]).name == body
           or m.body(m.geom_bodyid[d.contact[i].geom2]).name == body]
    return np.array([d.contact[i].pos for i in ids])


def test_an_attached_recording_draws_every_link_where_mujoco_has_it_and_forces_into_the_object(world, tmp_path):
    m, d = world.model, world.data
    mujoco.mj_forward(m, d)
    rec = TrialRecording(joint_names=["ur10e/shoulder_pan_joint"])
    rec.attach(world, target="cylinder")
    points = _table_contacts(world, "cylinder")
    assert len(points) >= 3
    rec.sample(d.time, d.qpos[:1], {}, points, ["body"] * len(points), np.ones(len(points)))
    path = tmp_path / "attached.mcap"
    rec.write(path)
    assert read_schemas(path)["/scene"] == "foxglove.SceneUpdate" and read_channels(path)["/scene"] == 1

    entities = {e["id"]: e for e in read_messages(path, "/scene")[0][1]["entities"]}
    assert {"world", "box", "sphere", "cylinder", "robot0:palm", "robot0:ffdistal", "ur10e/upper_arm_link"} <= set(entities)
    assert all(e["frame_locked"] and e["frame_id"] == e["id"] for e in entities.values())
    assert len(entities["robot0:palm"]["triangles"]) == 1 and len(entities["robot0:palm"]["triangles"][0]["indices"]) % 3 == 0
    tf = {t["child_frame_id"]: t for t in read_messages(path, "/tf")[0][1]["transforms"]}
    assert set(entities) - {"world"} | {TARGET_FRAME} == set(tf)

    def world_position(body: str, local: dict) -> np.ndarray:
        t = tf[body]
        q = np.array([t["rotation"][k] for k in "wxyz"])
        out = np.zeros(3)
        mujoco.mju_rotVecQuat(out, np.array([local[k] for k in "xyz"]), q)
        return out + np.array([t["translation"][k] for k in "xyz"])

    # a drawn primitive, placed by its body's transform, sits where MuJoCo has its geom
    palm_mesh = entities["robot0:palm"]["triangles"][0]["pose"]["position"]
    palm_geom = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("robot0:palm").id and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
                 and m.geom_group[g] == 1][0]
    np.testing.assert_allclose(world_position("robot0:palm", palm_mesh), d.geom_xpos[palm_geom], atol=1e-9)
    body_q = np.array([tf["robot0:palm"]["rotation"][k] for k in "wxyz"])
    mesh_q = np.array([entities["robot0:palm"]["triangles"][0]["pose"]["orientation"][k] for k in "wxyz"])
    composed, rot = np.zeros(4), np.zeros(9)
    mujoco.mju_mulQuat(composed, body_q, mesh_q)
    mujoco.mju_quat2Mat(rot, composed)
    np.testing.assert_allclose(rot, d.geom_xmat[palm_geom], atol=1e-9)  # and is turned as MuJoCo turns it
    arm_geom = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("ur10e/upper_arm_link").id][0]
    cylinder = entities["ur10e/upper_arm_link"]["cylinders"][0]["pose"]["position"]
    np.testing.assert_allclose(world_position("ur10e/upper_arm_link", cylinder), d.geom_xpos[arm_geom], atol=1e-9)
    np.testing.assert_allclose([tf[TARGET_FRAME]["translation"][k] for k in "xyz"], d.body("cylinder").xpos)

    # the table pushes the resting cylinder up: each arrow points up and ends at its contact point
    arrows = read_messages(path, "/contacts")[0][1]["entities"][0]["arrows"]
    assert len(arrows) == len(points)
    for arrow, p in zip(arrows, points):
        q = np.array([arrow["pose"]["orientation"][k] for k in "wxyz"])
        direction = np.zeros(3)
        mujoco.mju_rotVecQuat(direction, np.array([1.0, 0.0, 0.0]), q)
        assert direction[2] > 0.99
        tip = np.array([arrow["pose"]["position"][k] for k in "xyz"]) + direction * (arrow["shaft_length"] + arrow["head_length"])
        np.testing.assert_allclose(tip, p, atol=1e-9)


def test_attach_refuses_an_unknown_target_and_a_late_call(world):
    with pytest.raises(NafBenchError, match="no body"):
        TrialRecording(joint_names=[]).attach(world, target="no_such_object")
    rec = _synthetic(1)
    with pytest.raises(NafBenchError, match="before the first sample"):
        rec.attach(world)


@pytest.fixture(scope="module")
def lifted(tmp_path_factory):
    """An attached recording of a committed demo's lift test, written: (path, recording, config)."""
    from naf_bench.config import BenchConfig
    from naf_bench.eval.demos import load_demo
    from naf_bench.hand.constants import HAND_JOINTS
    from naf_bench.lift.protocol import LiftTest
    from naf_bench.robot.model import ARM_JOINTS
    from naf_bench.scene.tasks import scene_for

    cfg = BenchConfig()
    demo = load_demo("primitives_cylinder")
    lift = LiftTest(scene_for(demo.task, demo.seed, cfg.world), demo.target, demo.target_parts, cfg)
    rec = TrialRecording(joint_names=list(ARM_JOINTS + HAND_JOINTS))
    rec.attach(lift.world, demo.target)
    assert lift.run(demo.grasp, recording=rec).outcome == "success"
    rec.cloud_points, rec.cloud_colors = np.random.default_rng(0).random((100, 3)) * 0.1, np.full((100, 3), 90)
    path = tmp_path_factory.mktemp("lift") / "lift.mcap"
    rec.write(path)
    return path, rec, cfg


def test_an_attached_recording_of_a_lift_moves_the_hand_and_lifts_the_target(lifted):
    path, _, cfg = lifted
    counts = read_channels(path)
    assert counts["/scene"] == counts["/cloud"] == 1 and counts["/tf"] == counts["/joint_states"] == counts["/contacts"] > 100
    tfs = read_messages(path, "/tf")

    def z(i: int, frame: str) -> float:
        return next(t["translation"]["z"] for t in tfs[i][1]["transforms"] if t["child_frame_id"] == frame)

    assert z(-1, TARGET_FRAME) - z(0, TARGET_FRAME) > cfg.lift.success_height_m  # the target frame rises with the lift
    assert z(-1, "robot0:ffdistal") - z(0, "robot0:ffdistal") > 0.05  # and so do the finger links
    arrows = sum(len(e["arrows"]) for _, m in read_messages(path, "/contacts") for e in m["entities"])
    assert arrows > 100  # every contact of the grasp has its force arrow


def _resolve(message: dict, path: str) -> list:
    """Values of a Foxglove message path (after the topic) in a decoded message: fields, [i], [:] and {k=="v"}."""
    import re

    values = [message]
    for name, index, key, wanted in re.findall(r'\.?(\w+)|\[(\d+|:)\]|\{(\w+)=="([^"]*)"\}', path):
        if name:
            values = [v[name] for v in values]
        elif index == ":":
            values = [x for v in values for x in v]
        elif index:
            values = [v[int(index)] for v in values]
        else:
            values = [v for v in values if v[key] == wanted]
    return values


def test_the_foxglove_layout_shows_the_written_topics_and_plots_fields_they_hold(lifted):
    import json

    from naf_bench.paths import PROJECT_ROOT

    path, rec, _ = lifted
    layout = json.loads((PROJECT_ROOT / "docs" / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    three_d = panels["3D!nafbench"]
    assert three_d["followTf"] == "world"
    assert set(three_d["topics"]) == {"/scene", "/contacts", "/cloud", "/tf"}
    assert set(three_d["topics"]) <= set(read_channels(path))
    plotted = [series for pid, panel in panels.items() if pid.startswith("Plot!") for series in panel["paths"]]
    assert len(plotted) >= 6
    for series in plotted:
        topic, rest = series["value"].split(".", 1)
        last = read_messages(path, topic)[-1][1]
        values = _resolve(last, rest)
        assert len(values) == 1 and isinstance(values[0], float), series["value"]
        if topic == "/joint_states":  # the label names the joint the index picks
            joint = rec.joint_names[int(rest.split("[")[1].split("]")[0])]
            assert series["label"].split()[0] in joint, (series["label"], joint)
