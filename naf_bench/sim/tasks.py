"""Tasks: named scene samplers, registered by explicit decorator.

A task turns a numpy Generator into a :class:`~naf_bench.sim.world.Scene`.
``naf-bench list`` derives the task list from :data:`TASKS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from naf_bench.objects import primitives
from naf_bench.registry import Registry
from naf_bench.sim.geometry import yaw_quat
from naf_bench.sim.world import PlacedObject, Scene


@dataclass(frozen=True)
class Task:
    """A scene distribution. Subclasses implement :meth:`sample_scene`."""

    name: str
    description: str
    randomisation: str = ""
    """What varies between seeds (the task doc's "Randomisations")."""
    success: str = ""
    """What a trial must achieve (the task doc's "Success conditions")."""
    target_parts: tuple[str, ...] = field(default=())
    """Parts of the target object a demo may ask a grasp to touch."""

    def sample_scene(self, rng: np.random.Generator) -> Scene:
        raise NotImplementedError(f"task {self.name!r} does not implement sample_scene")


class TaskRegistry(Registry[Task]):
    """The task registry. The package's TOML task files (tasks/*.toml, read by
    :mod:`naf_bench.sim.scenes`) are registered the first time it is read, so
    importing this module reads no files."""

    def __init__(self) -> None:
        super().__init__("task")
        self._files_loaded = False

    def _load_files(self) -> None:
        if not self._files_loaded:
            from naf_bench.sim.scenes import register_package_tasks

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
    return TASKS.add(task.name, task)


@dataclass(frozen=True)
class PrimitivesTask(Task):
    """A box, a sphere and a cylinder resting on the table."""

    def sample_scene(self, rng: np.random.Generator) -> Scene:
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
        randomisation="Yaw of each object uniform in [0, 2 pi); the three sit about 12 +- 2 cm from the centre at random azimuth.",
        success="None: a sensing-only task.",
    )
)
