"""Stage 1, the scene: the tabletop world, the tasks that place objects on it, and settling them in physics.

- :mod:`~naf_bench.scene.world`: table, lights, cameras' mounts, objects compiled into MuJoCo;
- :mod:`~naf_bench.scene.tasks`: the task registry and :func:`~naf_bench.scene.tasks.scene_for`, the one settled
  scene of a (task, seed) that every later stage starts from;
- :mod:`~naf_bench.scene.placement`: the layouts of the paper's scenes (single, on a support box, in context);
- :mod:`~naf_bench.scene.taskfile`: the TOML task files; :mod:`~naf_bench.scene.settle`: rest checks, surfaces;
- :mod:`~naf_bench.scene.pictures`: pictures of settled scenes.
"""
