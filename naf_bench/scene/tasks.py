"""Tasks: named scene distributions, registered by explicit decorator, and the one way to get a trial's scene.

A task draws the unsettled drop poses of its objects from a numpy Generator
(:meth:`Task.draw_scene`); :meth:`Task.sample_scene` drops them in a private
MuJoCo world, lets them settle, rejects and redraws unusable scenes, and
returns the :class:`~naf_bench.scene.world.Scene` at its rest poses. Every
later stage (cameras, lift test, gym env, demos) starts from that one settled
scene, obtained through :func:`scene_for`, so the cloud the methods see and the
physics the lift test runs are the same world. ``naf-bench list`` derives the
task list from :data:`TASKS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from naf_bench.config import WorldConfig
from naf_bench.errors import NafBenchError
from naf_bench.geometry import yaw_quat
from naf_bench.objects import primitives
from naf_bench.registry import Registry
from naf_bench.scene.settle import (
    REST_SPEED_M_S,
    REST_SPIN_RAD_S,
    WORKSPACE_HALF_M,
    rest_report,
    settle_scene,
)
from naf_bench.scene.world import PlacedObject, Scene, SimulationError, World


@dataclass(frozen=True)
class Task:
    """A scene distribution. Subclasses implement :meth:`draw_scene` (and may add checks in :meth:`reject`)."""

    name: str
    description: str
    randomisation: str = ""
    """What varies between seeds (the task doc's "Randomisations")."""
    success: str = ""
    """What a trial must achieve (the task doc's "Success conditions")."""
    target_parts: tuple[str, ...] = field(default=())
    """Parts of the target object a demo may ask a grasp to touch."""
    settle_time_s: float | None = None
    """Simulated time the dropped objects settle (s); None: the world config's ``settle_time_s``."""
    max_attempts: int = 10
    """Drops tried before the task gives up with an error."""
    source: str = ""
    """Where the task is defined (its file, or empty for a task defined in code)."""

    def draw_scene(self, rng: np.random.Generator) -> Scene:
        """The objects' drop poses (not yet settled), drawn from ``rng``."""
        raise NotImplementedError(f"task {self.name!r} does not implement draw_scene")

    def reject(self, scene: Scene, sim: World) -> str | None:
        """Why a settled scene is unusable (an object not at rest on the table or box, or out of the workspace), or None."""
        for name, state in rest_report(sim).items():
            if not state.supported:
                return f"{name} not resting on the table or box"
            if state.speed_m_s > REST_SPEED_M_S or state.spin_rad_s > REST_SPIN_RAD_S:
                return f"{name} still moving"
            if max(abs(state.position[0]), abs(state.position[1])) > WORKSPACE_HALF_M:
                return f"{name} left the workspace"
        return None

    def sample_scene(self, rng: np.random.Generator, world: WorldConfig | None = None) -> Scene:
        """A settled scene; ``world`` gives the physics (default :class:`WorldConfig`)."""
        world = WorldConfig() if world is None else world
        duration = world.settle_time_s if self.settle_time_s is None else self.settle_time_s
        reasons: dict[str, int] = {}
        for _ in range(self.max_attempts):
            try:
                settled, sim = settle_scene(self.draw_scene(rng), world, duration)
            except SimulationError as exc:
                reasons[str(exc)] = reasons.get(str(exc), 0) + 1
                continue
            problem = self.reject(settled, sim)
            if problem is None:
                return settled
            reasons[problem] = reasons.get(problem, 0) + 1
        tally = "; ".join(f"{k} ({n}x)" for k, n in sorted(reasons.items()))
        where = f" ({self.source})" if self.source else ""
        raise NafBenchError(f"task {self.name!r}{where}: no acceptable scene in {self.max_attempts} drops: {tally}")


class TaskRegistry(Registry[Task]):
    """The task registry. The package's TOML task files (tasks/*.toml, read by
    :mod:`naf_bench.scene.taskfile`) are registered the first time it is read, so
    importing this module reads no files."""

    def __init__(self) -> None:
        super().__init__("task")
        self._files_loaded = False

    def _load_files(self) -> None:
        if not self._files_loaded:
            from naf_bench.scene.taskfile import register_package_tasks

            register_package_tasks(self)  # raises before registering anything if a file is malformed
            self._files_loaded = True

    def get(self, name: str) -> Task:
        self._load_files()
        return super().get(name)

    def names(self) -> list[str]:
        self._load_files()
        return super().names()

    def __contains__(self, name: object) -> bool:
        self._load_files()
        return super().__contains__(name)

    def __len__(self) -> int:
        self._load_files()
        return super().__len__()


TASKS: TaskRegistry = TaskRegistry()


def register_task(task: Task) -> Task:
    """Add a task to :data:`TASKS` (duplicate names raise)."""
    return TASKS.register(task)


def seed_streams(seed: int, n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from one integer seed."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


SCENE_STREAM = 0
"""Index of the scene's stream in ``seed_streams(seed, 3)``; the sensors use the other two (noise, RANSAC)."""


def scene_for(task: str | Task, seed: int, world: WorldConfig | None = None) -> Scene:
    """The settled scene of ``task`` with ``seed`` under ``world``'s physics: the one scene cameras, lift test,
    demos and gym env all start from."""
    task = TASKS.get(task) if isinstance(task, str) else task
    return task.sample_scene(seed_streams(seed, 3)[SCENE_STREAM], world)


@dataclass(frozen=True)
class PrimitivesTask(Task):
    """A box, a sphere and a cylinder resting on the table."""

    def draw_scene(self, rng: np.random.Generator) -> Scene:
        objs = [
            primitives.box("box", (0.10, 0.07, 0.06)),
            primitives.sphere("sphere", 0.045),
            primitives.cylinder("cylinder", 0.035, 0.12),
        ]
        base_angles = np.array([0.0, 2.1, 4.2]) + rng.uniform(0, 2 * np.pi)
        placed = []
        for obj, ang in zip(objs, base_angles):
            radius = 0.12 + rng.uniform(-0.02, 0.02)
            xy = radius * np.array([np.cos(ang), np.sin(ang)])
            pos = (float(xy[0]), float(xy[1]), float(-obj.min_z + 0.002))
            role = "target" if obj.name == "cylinder" else "distractor"
            placed.append(PlacedObject(obj, pos, tuple(yaw_quat(rng.uniform(0, 2 * np.pi))), role=role))
        return Scene(self.name, tuple(placed), target="cylinder", segmentation="ransac")


register_task(
    PrimitivesTask(
        name="primitives",
        description="A box, a sphere and a cylinder (the target) on the table: the pipeline's smoke scene.",
        randomisation="Yaw of each object uniform in [0, 2 pi); the three sit about 12 +- 2 cm from the centre at random "
                      "azimuth; dropped 2 mm and settled.",
        success="None: a sensing-only task.",
    )
)
