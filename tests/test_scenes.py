"""Scenes of the paper's tables: task files, settling, determinism, placement rules, the CLI pictures."""

from pathlib import Path

import numpy as np
import pytest

from naf_bench.cli import main
from naf_bench.config import WorldConfig, CameraConfig
from naf_bench.errors import NafBenchError
from naf_bench.geometry import quat_to_mat
from naf_bench.objects.library import load_object
from naf_bench.objects.parts import part_id
from naf_bench.scene.placement import SceneTask
from naf_bench.scene.settle import SUPPORT_NAME, object_surface_world, part_exposure, rest_report
from naf_bench.paths import TASKS_DIR
from naf_bench.scene.taskfile import load_task_file
from naf_bench.scene.tasks import TASKS, scene_for
from naf_bench.scene.world import build_world

REQUIRED = ["monkey_in_context", "horse_in_context", "giraffe", "rhino", "horse", "thor_hammer", "rubber_mallet",
            "nail_hammer", "monkey", "dinosaur"]
SCENE_TASKS = [n for n in TASKS.names() if isinstance(TASKS.get(n), SceneTask)]

# (demo task, demo part, test task) of every row of DESIGN.md section 1
PAPER_ROWS = [
    ("monkey", "right_arm", "monkey_in_context"),
    ("monkey", "back", "monkey_in_context"),
    ("monkey", "back", "horse_in_context"),
    ("horse", "back", "giraffe"),
    ("giraffe", "back", "rhino"),
    ("rhino", "back", "horse"),
    ("horse", "back", "giraffe"),
    ("horse", "back", "giraffe"),
    ("nail_hammer", "handle", "thor_hammer"),
    ("thor_hammer", "handle", "rubber_mallet"),
    ("rubber_mallet", "handle", "nail_hammer"),
]


def _scene(name: str, seed: int):
    return scene_for(name, seed)


@pytest.fixture(scope="module")
def settled():
    """Seed 0 of every task file, settled by its sampler."""
    return {name: _scene(name, 0) for name in SCENE_TASKS}


def test_every_task_of_the_paper_is_registered_and_listed(capsys):
    for name in REQUIRED:
        assert name in TASKS
    assert "primitives" in TASKS
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in REQUIRED + ["primitives"]:
        assert f"  {name} " in out


@pytest.mark.parametrize("name", SCENE_TASKS)
def test_task_settles_at_rest_on_the_table_or_box(settled, name):
    """The sampler settles for the task's settle_time_s (<= 2 s); a world rebuilt from the scene stays put."""
    task, scene = TASKS.get(name), settled[name]
    assert task.settle_time_s <= 2.0
    world = build_world(scene, WorldConfig(), CameraConfig())
    start = {p.model.name: np.asarray(p.pos) for p in scene.objects}
    world.settle(0.5)  # raises SimulationError on NaN or divergence
    assert np.all(np.isfinite(world.data.qpos))
    for obj, state in rest_report(world).items():
        assert state.supported, f"{obj} not on the table or box"
        assert state.speed_m_s < 0.01 and state.spin_rad_s < 0.1, obj
        assert np.linalg.norm(state.position - start[obj]) < 0.003, obj
        assert max(abs(state.position[0]), abs(state.position[1])) < 0.4


@pytest.mark.parametrize("name", [n for n in TASKS.names() if n not in SCENE_TASKS])
def test_other_tasks_settle_within_2_s(name):
    scene = _scene(name, 0)
    world = build_world(scene, WorldConfig(), CameraConfig())
    world.settle(2.0)
    for obj, state in rest_report(world).items():
        assert state.supported and state.speed_m_s < 0.01 and state.spin_rad_s < 0.1, obj


@pytest.mark.parametrize("name", ["monkey", "nail_hammer", "horse_in_context"])
def test_same_seed_same_scene_and_other_seeds_other_poses(settled, name):
    a, b = settled[name], _scene(name, 0)
    assert [(p.model.name, p.pos, p.quat) for p in a.objects] == [(p.model.name, p.pos, p.quat) for p in b.objects]
    poses = {tuple(np.round(_scene(name, seed).objects[-1 if name == "nail_hammer" else 0].pos, 6)) for seed in (1, 2)}
    poses.add(tuple(np.round(a.objects[-1 if name == "nail_hammer" else 0].pos, 6)))
    assert len(poses) == 3


def _yaw(quat) -> float:
    w, x, y, z = quat
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


@pytest.mark.parametrize("name", ["monkey", "horse", "giraffe", "rhino", "dinosaur"])
def test_single_object_scenes_keep_the_yaw_range_and_stay_upright(name):
    task = TASKS.get(name)
    p = task.placement
    for seed in (0, 1, 2):
        scene = _scene(name, seed)
        (placed,) = scene.objects
        assert scene.target == placed.model.name and placed.role == "target" and scene.segmentation == "simulator"
        dyaw = (_yaw(placed.quat) - p.yaw_nominal_deg + 180) % 360 - 180
        assert abs(dyaw) <= p.yaw_range_deg + 2.0
        up = np.asarray(placed.quat)
        tilt = np.degrees(2 * np.arcsin(min(1.0, np.hypot(up[1], up[2]))))
        assert tilt < 5.0  # still standing
        assert max(abs(placed.pos[0]), abs(placed.pos[1])) < p.position_jitter_m + 0.02


@pytest.mark.parametrize("name", ["nail_hammer", "thor_hammer", "rubber_mallet"])
def test_tools_rest_on_the_box_with_the_handle_overhanging_towards_the_arm(settled, name):
    scene = settled[name]
    roles = {p.role for p in scene.objects}
    assert roles == {"support", "target"}
    box = next(p for p in scene.objects if p.role == "support")
    assert box.fixed and box.model.name == SUPPORT_NAME and box.model.part_labels == ("support",)
    world = build_world(scene, WorldConfig(), CameraConfig())
    verts, faces, ids = object_surface_world(world, scene.target)
    handle = verts[faces[ids == part_id("handle")]].reshape(-1, 3)
    box_left = -TASKS.get(name).placement.support_size_m[0] / 2
    assert handle[:, 0].min() < box_left - 0.05  # at least 5 cm of handle beyond the box edge
    assert verts[:, 2].min() > 0.02  # nothing reaches down to the table: the box holds it up


@pytest.mark.parametrize("name", ["monkey_in_context", "horse_in_context"])
def test_in_context_scenes_have_3_to_6_distractors_near_the_target_and_expose_its_parts(name):
    task = TASKS.get(name)
    tilts = []
    for seed in (0, 1):
        scene = _scene(name, seed)
        distractors = [p for p in scene.objects if p.role == "distractor"]
        assert 3 <= len(distractors) <= 6 and scene.segmentation == "ransac"
        target = next(p for p in scene.objects if p.role == "target")
        for d in distractors:
            assert np.linalg.norm(np.asarray(d.pos[:2]) - target.pos[:2]) < 0.35
        world = build_world(scene, WorldConfig(), CameraConfig())
        for label, fraction in part_exposure(world, scene.target, task.target_parts).items():
            assert fraction >= task.placement.min_exposed_fraction, label
        tilts.append(target.quat)
    assert not np.allclose(tilts[0], tilts[1])


def _tilt_deg(quat) -> float:
    """Angle (deg) between the object frame's z axis and the world's."""
    from naf_bench.geometry import quat_to_mat

    return float(np.degrees(np.arccos(np.clip(quat_to_mat(np.asarray(quat))[2, 2], -1.0, 1.0))))


def _paper_in_context_tasks() -> list[str]:
    from naf_bench.eval.experiments import load_experiments

    return sorted({row.test for row in load_experiments().rows if TASKS.get(row.test).layout == "in_context"})


@pytest.mark.parametrize("name", _paper_in_context_tasks())
def test_paper_in_context_targets_stand_upright_within_their_heading_range(name):
    """Seeds 0-9 of the in-context tasks of the paper's tables: the settled target's up axis within 10 deg of the
    world's, its heading within the task's range; every object released upright (the toppled variant is apart)."""
    from naf_bench.scene.tasks import SCENE_STREAM, seed_streams

    task = TASKS.get(name)
    p = task.placement
    assert p.target_orientation == "upright" and p.distractor_orientation == "upright"
    for seed in range(10):
        scene = _scene(name, seed)
        target = next(o for o in scene.objects if o.role == "target")
        assert _tilt_deg(target.quat) < 10.0, f"seed {seed}: target tilted {_tilt_deg(target.quat):.1f} deg"
        heading = (_yaw(target.quat) - p.yaw_nominal_deg + 180) % 360 - 180
        assert abs(heading) <= p.yaw_range_deg + 3.0, f"seed {seed}: heading {heading:.1f} deg from nominal"
    released = task.draw_scene(seed_streams(0, 3)[SCENE_STREAM])
    assert all(_tilt_deg(o.quat) < 1e-6 for o in released.objects)


@pytest.mark.parametrize("name", ["monkey_in_context", "horse_in_context"])
def test_in_context_drop_footprints_do_not_overlap(name):
    from naf_bench.scene.placement import _footprint, _polygons_overlap

    task = TASKS.get(name)
    for seed in range(5):
        drawn = task.draw_scene(np.random.default_rng(seed))
        outlines = [_footprint(o.model, np.asarray(o.quat), o.pos[:2]) for o in drawn.objects]
        for i in range(len(outlines)):
            for j in range(i):
                assert not _polygons_overlap(outlines[i], outlines[j], 0.0), (seed, drawn.objects[i].model.name, drawn.objects[j].model.name)


@pytest.mark.parametrize("name", _paper_in_context_tasks())
def test_paper_scene_distractors_leave_room_for_the_hand_and_the_arms_side_clear(name):
    """Drawn scenes keep every distractor's footprint target_clearance_m from the target's and its drop point out of
    the arm's side (world -x, +- arm_side_clear_deg as seen from the target)."""
    from naf_bench.scene.placement import _footprint, _polygons_overlap

    p = TASKS.get(name).placement
    assert p.target_clearance_m >= 0.05 and p.arm_side_clear_deg >= 45.0
    for seed in range(5):
        drawn = TASKS.get(name).draw_scene(np.random.default_rng(seed))
        target = next(o for o in drawn.objects if o.role == "target")
        outline = _footprint(target.model, np.asarray(target.quat), target.pos[:2])
        for o in drawn.objects:
            if o.role != "distractor":
                continue
            offset = np.asarray(o.pos[:2]) - np.asarray(target.pos[:2])
            from_arm_side = np.degrees(np.arccos(np.clip(-offset[0] / np.linalg.norm(offset), -1.0, 1.0)))
            assert from_arm_side >= p.arm_side_clear_deg - 1e-6, (seed, o.model.name, from_arm_side)
            near = _polygons_overlap(outline, _footprint(o.model, np.asarray(o.quat), o.pos[:2]), p.target_clearance_m - 1e-4)
            assert not near, (seed, o.model.name)


def test_monkey_scene_distractors_stay_out_of_both_demo_hands_way():
    """Every distractor of monkey_in_context keeps hand_clearance_m from each monkey demo's palm-to-forearm axis,
    moved with the drawn target, wherever the axis runs below the distractor's top."""
    from naf_bench.scene.placement import _footprint, _polygon_distance, hand_axes

    p = TASKS.get("monkey_in_context").placement
    assert set(p.clear_of_demo_grasps) == {"monkey_right_arm", "monkey_back"}
    for seed in range(5):
        drawn = TASKS.get("monkey_in_context").draw_scene(np.random.default_rng(seed))
        target = next(o for o in drawn.objects if o.role == "target")
        lowest = (target.model.vertices @ quat_to_mat(np.asarray(target.quat)).T)[:, 2].min()
        axes = hand_axes(p.clear_of_demo_grasps, target.quat, (target.pos[0], target.pos[1], -lowest))
        assert all(len(axis) == 21 and np.linalg.norm(axis[-1] - axis[0]) > 0.39 for axis in axes)
        for o in drawn.objects:
            if o.role != "distractor":
                continue
            heights = (o.model.vertices @ quat_to_mat(np.asarray(o.quat)).T)[:, 2]
            outline = _footprint(o.model, np.asarray(o.quat), o.pos[:2])
            for axis in axes:
                low = axis[axis[:, 2] - p.hand_clearance_m < heights.max() - heights.min()]
                if len(low):
                    assert _polygon_distance(low[:, :2], outline).min() >= p.hand_clearance_m, (seed, o.model.name)


def test_polygon_distance_is_zero_inside_and_the_edge_distance_outside():
    from naf_bench.scene.placement import _polygon_distance

    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    got = _polygon_distance(np.array([[0.5, 0.5], [1.5, 0.5], [2.0, 2.0], [-0.3, 0.2]]), square)
    assert np.allclose(got, [0.0, 0.5, np.sqrt(2.0), 0.3])
    assert np.allclose(_polygon_distance(np.array([[1.5, 0.5]]), square[::-1]), [0.5])  # either winding


def test_the_toppled_variants_topple_and_stay_out_of_the_paper_tables():
    from naf_bench.eval.experiments import load_experiments

    exp = load_experiments()
    for name in ("monkey_in_context_toppled", "horse_in_context_toppled"):
        p = TASKS.get(name).placement
        assert p.target_orientation == "so3" and p.distractor_orientation == "so3"
        assert all(row.test != name for row in exp.rows)
    tilts = [_tilt_deg(next(o for o in _scene("monkey_in_context_toppled", seed).objects if o.role == "target").quat)
             for seed in range(4)]
    assert sum(t > 30.0 for t in tilts) >= 2, tilts


@pytest.mark.parametrize("row", PAPER_ROWS, ids=[f"{d}-{p}->{t}" for d, p, t in PAPER_ROWS])
def test_every_demo_part_exists_on_the_test_object(row):
    demo_task, part, test_task = row
    demo, test = TASKS.get(demo_task), TASKS.get(test_task)
    assert part in demo.target_parts and part in test.target_parts
    for inst in test.instances:
        assert part in load_object(test.target_category, inst).part_labels
    for inst in demo.instances:
        assert part in load_object(demo.target_category, inst).part_labels


def test_experiment_rows_name_registered_tasks():
    experiments = pytest.importorskip("naf_bench.eval.experiments")
    exp = experiments.load_experiments()
    for row in exp.rows:
        assert row.test in TASKS and all(ref.task in TASKS for ref in row.pretrain)


GOOD = """
description = "d"
layout = "single"
[target]
category = "horse"
[randomisation]
yaw_range_deg = 30.0
[success]
target_parts = ["back"]
"""

BAD = [
    ("unknown-top", 'colour = "red"\n' + GOOD, "field 'colour': unknown field"),
    ("missing-layout", GOOD.replace('layout = "single"\n', ""), "'layout': missing"),
    ("bad-layout", GOOD.replace('"single"', '"floating"'), "'layout': expected one of"),
    ("unknown-category", GOOD.replace('"horse"', '"unicorn"'), "'target.category': unknown target category 'unicorn'"),
    ("distractor-target", GOOD.replace('"horse"', '"mug"'), "'target.category'"),
    ("bad-instance", GOOD.replace('category = "horse"', 'category = "horse"\ninstances = [7]'), "'target.instances'"),
    ("part-not-on-object", GOOD.replace('["back"]', '["handle"]'), "'success.target_parts': horse instance 0 has no part 'handle'"),
    ("unknown-randomisation", GOOD.replace("yaw_range_deg", "yaw_spread_deg"), "'randomisation.yaw_spread_deg': unknown field"),
    ("wrong-type", GOOD.replace("30.0", '"wide"'), "'randomisation.yaw_range_deg': expected a number"),
    ("out-of-range", GOOD.replace("30.0", "400.0"), "'randomisation.yaw_range_deg': expected 0..180"),
    ("layout-field-mismatch", GOOD.replace("yaw_range_deg = 30.0", "distractor_count = [3, 6]"), "'randomisation.distractor_count'"),
    ("bad-count", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", "distractor_count = [5, 2]"),
     "'randomisation.distractor_count'"),
    ("bad-distractor", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", 'distractor_categories = ["horse"]'),
     "'randomisation.distractor_categories': 'horse' is not a distractor"),
    ("animal-on-box", GOOD.replace('"single"', '"on_support"').replace("yaw_range_deg = 30.0", ""), "'layout': 'on_support' is for tools"),
    ("settle-too-long", GOOD.replace('layout = "single"', 'layout = "single"\nsettle_time_s = 5.0'), "'settle_time_s'"),
    ("missing-success", GOOD[: GOOD.index("[success]")], "field 'success': missing (required)"),
    ("target-not-a-table", GOOD.replace('[target]\ncategory = "horse"\n', 'target = "horse"\n'), "field 'target': expected a table"),
    ("bad-instance-type", GOOD.replace('category = "horse"', 'category = "horse"\ninstances = [0, "1"]'),
     "field 'target.instances[1]': expected an integer, got '1'"),
    ("bad-distance", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", "distractor_distance_m = [0.3, 0.1]"),
     "field 'randomisation.distractor_distance_m': expected [min, max] with 0.0 <= min <= max, got [0.3, 0.1]"),
    ("bad-orientation", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", 'target_orientation = "yaw"'),
     "field 'randomisation.target_orientation': expected 'upright' or 'so3', got 'yaw'"),
    ("bad-clearance", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", "target_clearance_m = -0.1"),
     "field 'randomisation.target_clearance_m': expected 0..0.2, got -0.1"),
    ("bad-fraction", GOOD.replace('layout = "single"', 'layout = "in_context"').replace("yaw_range_deg = 30.0", "min_exposed_fraction = 1.5"),
     "field 'randomisation.min_exposed_fraction': expected 0..1, got 1.5"),
]


def test_a_good_task_file_loads(tmp_path):
    path = tmp_path / "my_horse.toml"
    path.write_text(GOOD)
    task = load_task_file(path)
    assert task.name == "my_horse" and task.target_parts == ("back",) and "30 deg" in task.randomisation


@pytest.mark.parametrize("text, message", [(t, m) for _, t, m in BAD], ids=[i for i, _, _ in BAD])
def test_a_malformed_task_file_names_the_file_and_the_bad_field(tmp_path, text, message):
    path = tmp_path / "broken.toml"
    path.write_text(text)
    with pytest.raises(NafBenchError, match="broken.toml") as info:
        load_task_file(path)
    assert message in str(info.value)


def test_invalid_toml_is_a_clear_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("description = \n")
    with pytest.raises(NafBenchError, match="broken.toml: not valid TOML"):
        load_task_file(path)


def test_every_package_task_file_is_documented():
    readme = (TASKS_DIR / "README.md").read_text()
    for name in SCENE_TASKS:
        assert f"`{name}`" in readme
        assert f"- Randomisations: {TASKS.get(name).randomisation}\n" in readme, f"{name}: tasks/README.md is stale"


def test_target_surface_in_the_world_frame_after_settling(settled):
    scene = settled["horse"]
    world = build_world(scene, WorldConfig(), CameraConfig())
    world.settle(0.2)
    verts, faces, ids = object_surface_world(world, scene.target)
    assert abs(verts[:, 2].min()) < 0.004  # standing on the table top
    assert len(ids) == len(faces) and part_id("back") in ids
    back = verts[faces[ids == part_id("back")]].reshape(-1, 3)
    assert back[:, 2].mean() > verts[:, 2].mean()  # the back is up


def test_render_horse_in_context_cloud_carries_part_ids(tmp_path):
    from naf_bench.sensing.pointcloud import read_ply

    assert main(["render", "--task", "horse_in_context", "--seed", "3", "--out", str(tmp_path)]) == 0
    cloud = read_ply(tmp_path / "cloud.ply")
    horse = cloud.part_ids[cloud.object_ids == 1]  # the target is the scene's first object
    assert len(horse) > 200
    assert part_id("back") in set(horse.tolist()) and part_id("body") not in set(horse.tolist())
    assert len(set(np.unique(cloud.object_ids).tolist()) - {1}) >= 2  # distractors survive RANSAC too
    assert part_id("body") in set(cloud.part_ids[cloud.object_ids > 1].tolist())


def test_show_writes_a_picture(tmp_path):
    out = tmp_path / "monkey.png"
    assert main(["show", "--task", "monkey", "--task", "thor_hammer", "--seed", "0", "--out", str(out)]) == 0
    from PIL import Image

    assert Image.open(out).size[0] > 600


def test_show_unknown_task_exits_2(tmp_path, capsys):
    assert main(["show", "--task", "unicorn", "--out", str(tmp_path / "x.png")]) == 2
    assert "unknown task 'unicorn'" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_scene_pictures_of_every_table_row_are_committed():
    folder = Path(__file__).resolve().parents[1] / "results" / "figures" / "scenes"
    assert len(list(folder.glob("*.png"))) >= len(PAPER_ROWS)
