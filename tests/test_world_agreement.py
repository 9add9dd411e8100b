"""The cameras and the lift test see one world: the settled scene of (task, seed) under the configured physics.

Poses are world frame (m; quaternions w, x, y, z), z up from the table top.
"""

import numpy as np
import pytest

from naf_bench.config import BenchConfig, WorldConfig, apply_overrides
from naf_bench.lift.protocol import LiftTest
from naf_bench.scene.settle import object_surface_world
from naf_bench.scene.tasks import scene_for
from naf_bench.scene.world import build_world
from naf_bench.sensing.observe import observe

SEED = 0
FAMILIES = {"primitives": "primitives", "single": "giraffe", "on_support": "nail_hammer", "in_context": "monkey_in_context"}
"""One task of each scene family (the primitives smoke task and the three task-file layouts)."""


def _poses(world) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Position (m) and quaternion of every scene object in a world's current state."""
    return {p.model.name: world.object_pose(p.model.name) for p in world.scene.objects}


def _lift_test(scene, cfg: BenchConfig) -> LiftTest:
    """A lift test of the scene's target (its first part: the start poses do not depend on the parts)."""
    target = next(p for p in scene.objects if p.model.name == scene.target)
    return LiftTest(scene, scene.target, [target.model.parts[0].label], cfg)


def _lift_start_poses(lift: LiftTest) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    data = lift.world.data
    return {p.model.name: (data.body(p.model.name).xpos.copy(), data.body(p.model.name).xquat.copy()) for p in lift.scene.objects}


def _assert_same_poses(seen: dict, start: dict, tol: float = 1e-9) -> None:
    assert seen.keys() == start.keys()
    for name in seen:
        assert np.abs(seen[name][0] - start[name][0]).max() <= tol, f"{name} position"
        assert np.abs(seen[name][1] - start[name][1]).max() <= tol, f"{name} orientation"


def _observed_poses(task: str, cfg: BenchConfig) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    world = observe(task, SEED, cfg).world
    assert world.data.time == 0.0, f"the cameras saw the scene after {world.data.time} s more physics"
    return _poses(world)


@pytest.mark.parametrize("task", FAMILIES.values(), ids=FAMILIES.keys())
def test_observed_poses_are_the_lift_test_start_poses(task):
    """The cameras see the objects where the lift test's physics starts them (nothing stepped in between)."""
    cfg = BenchConfig()
    seen = _observed_poses(task, cfg)
    start = _lift_start_poses(_lift_test(scene_for(task, SEED, cfg.world), cfg))
    _assert_same_poses(seen, start)


@pytest.mark.parametrize("override", ["world.object_friction=0.5", "world.timestep_s=0.001"])
def test_world_settings_reach_scene_sampling_and_sensing(override):
    """``--set world.*`` changes how the scene settles, and the cameras see the scene settled that way."""
    other = apply_overrides(BenchConfig(), [override])
    default_scene, other_scene = scene_for("primitives", SEED, WorldConfig()), scene_for("primitives", SEED, other.world)
    moved = max(np.abs(np.subtract(a.pos, b.pos)).max() for a, b in zip(default_scene.objects, other_scene.objects))
    assert moved > 1e-6, f"{override} did not change the settled poses"
    seen = _observed_poses("primitives", other)
    _assert_same_poses(seen, _lift_start_poses(_lift_test(other_scene, other)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_primitives_start_at_rest_on_the_table(seed):
    """Lowest surface point within 1 mm of the table top (z = 0), and no object falls or slides once released."""
    world = build_world(scene_for("primitives", seed, WorldConfig()), WorldConfig(), BenchConfig().camera)
    start = _poses(world)
    for name in start:
        lowest = float(object_surface_world(world, name)[0][:, 2].min())
        assert abs(lowest) < 1e-3, f"{name}: lowest point at z = {lowest * 1000:.2f} mm"
    world.settle(0.5)
    for name, (pos, _) in _poses(world).items():
        assert np.linalg.norm(pos - start[name][0]) < 1e-4, f"{name} moved after release"
