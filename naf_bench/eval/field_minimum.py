"""The field-minimum diagnostic: where does a transfer fail, in the scene, in the field, or in the search?

Beside each trial's executed grasp, the same optimisation (the method's field, the demo's target features, the
same energy and schedule) is started once more, from the ground-truth grasp of that test scene, and its end is
lift-tested like any grasp:

- same object (the two monkey rows): the demo grasp carried by the true object motion
  (:func:`naf_bench.methods.oracle.moved_demo_grasp`);
- another object: the oracle's grasp of that scene and seed, i.e. the first reachable candidate of the demo
  synthesiser on the test object's demo part that the lift test lifts (what the oracle trial of the same seed
  executes), cached on disk because every method of the row shares it.

Read with the oracle's row (can the scene be solved?) and the method's own trial (did the search find it?):
an oracle success, a field-minimum success and a method failure is the search's failure; a field-minimum
failure is the field's (its minimum near the truth does not hold the object). Only this diagnostic and the
oracle read ground truth; no method's start, search or selection does.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from naf_bench.eval import stages
from naf_bench.eval.records import software_versions
from naf_bench.io import atomic_write_json
from naf_bench.paths import cache_folder

CACHE_FORMAT = 1
"""Version of the cached oracle grasps' layout and of how they are found; bump it when either changes."""


@dataclass(frozen=True)
class TruthGrasp:
    """The ground-truth grasp of a test scene (world frame): palm position (m), rotation (3x3), joints (rad)."""

    position: np.ndarray
    rotation: np.ndarray
    joints: np.ndarray
    source: str
    """"moved_demo" (same object) or "oracle" (the oracle's executed grasp)."""
    lifted: bool | None
    """Whether the oracle's grasp lifted (None for a moved demo: it is not screened)."""


def rotation_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees) of the rotation between two 3x3 rotation matrices."""
    c = (np.trace(np.asarray(a, dtype=np.float64).T @ np.asarray(b, dtype=np.float64)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _oracle_key(ctx: stages.RowContext, seed: int) -> str | None:
    """What the oracle's grasp of (test task, seed) depends on; None when the code version is unknown or has
    uncommitted edits (then nothing is cached)."""
    versions = software_versions()
    if not versions.get("git_commit") or versions.get("git_dirty") is not False:
        return None
    cfg = ctx.cfg
    settings = {k: dataclasses.asdict(getattr(cfg, k)) for k in ("world", "robot", "hand", "lift", "synthesis")}
    grasp = ctx.demo.grasp
    payload = {"format": CACHE_FORMAT, "commit": versions["git_commit"], "task": ctx.row.test, "seed": int(seed),
               "demo": ctx.demo.name, "parts": list(ctx.demo.target_parts),
               "grasp": [np.asarray(grasp.position).tolist(), np.asarray(grasp.rotation).tolist(), np.asarray(grasp.joints).tolist()],
               "settings": settings}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


def _oracle_grasp(sensed: stages.SensedScene, ctx: stages.RowContext, lift_test) -> TruthGrasp:
    """The grasp the oracle's trial of this scene and seed executes (its generator seeded the same way)."""
    from naf_bench.methods import METHODS

    oracle = METHODS.get("oracle")
    seed = int(sensed.request.seed)
    folder = cache_folder(ctx.cfg.fields.cache_dir)
    key = _oracle_key(ctx, seed)
    path = None if folder is None or key is None else folder / "ground_truth" / f"{key}.json"
    if path is not None and path.is_file():
        d = json.loads(path.read_text())
        return TruthGrasp(np.asarray(d["position"]), np.asarray(d["rotation"]), np.asarray(d["joints"]), "oracle", d["lifted"])
    generator = torch.Generator().manual_seed(seed)  # as stages.transfer seeds the oracle's own trial
    result = oracle.transfer(ctx.hand, None, None, None, ctx.cfg, generator, ground_truth=stages.ground_truth(sensed, ctx))
    chosen, checked = stages.choose_reachable(ctx.hand, result, lift_test, oracle.restart, screen_by_lift=True)
    lifted = any(c.get("outcome") == "success" for c in checked)
    truth = TruthGrasp(np.asarray(chosen.position), np.asarray(chosen.rotation), np.asarray(chosen.joints), "oracle", lifted)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)  # the first ground truth of a cache folder makes its folder
        atomic_write_json(path, {"position": truth.position, "rotation": truth.rotation, "joints": truth.joints,
                                 "lifted": lifted, "task": ctx.row.test, "seed": seed, "demo": ctx.demo.name})
    return truth


def truth_grasp(sensed: stages.SensedScene, ctx: stages.RowContext, lift_test) -> TruthGrasp:
    """The ground-truth grasp the field-minimum descent starts from (see the module docstring)."""
    from naf_bench.methods.oracle import moved_demo_grasp

    truth = stages.ground_truth(sensed, ctx)
    if truth.same_object:
        position, rotation, joints = moved_demo_grasp(truth)
        return TruthGrasp(position, rotation, joints, "moved_demo", None)
    return _oracle_grasp(sensed, ctx, lift_test)


def field_minimum(scene_field: stages.SceneField, sensed: stages.SensedScene, ctx: stages.RowContext,
                  executed) -> dict:
    """The diagnostic for one trial, as the record's ``field_minimum`` section: the descent from the truth
    (``start``, its ``energy`` and how far it moved), its lift ``outcome``, and how the executed grasp
    (``executed``, an :class:`~naf_bench.optim.transfer.OptimResult`) compares: energy gap (executed / minimum - 1),
    palm distance and angle from the truth, and the executed hand's query points' mean distance from the target object
    (any part; m)."""
    from naf_bench.lift.protocol import Grasp, LiftTest
    from naf_bench.optim.transfer import transfer_grasp

    t0 = time.perf_counter()
    scene = sensed.scene
    test = LiftTest(scene, scene.target, ctx.demo.target_parts, ctx.cfg)
    truth = truth_grasp(sensed, ctx, test)
    start = ctx.hand.pack(truth.position[None], truth.rotation[None], truth.joints[None])
    generator = torch.Generator().manual_seed(int(sensed.request.seed))
    result = transfer_grasp(ctx.hand, scene_field.field, ctx.demo_features, scene_field.featured.features.points,
                            ctx.cfg.optim, generator, start=start, demo_rotation=ctx.demo.grasp.rotation,
                            demo_distances=ctx.demo_distances)
    lifted = test.run(Grasp(result.position, result.rotation, result.joints))  # an unreachable grasp is an outcome
    return {
        "start": truth.source, "start_lifted": truth.lifted,
        "energy": float(result.energy), "executed_energy": float(executed.energy),
        "energy_gap": float(executed.energy / result.energy - 1.0) if result.energy else None,
        "moved_m": float(np.linalg.norm(result.position - truth.position)),
        "turned_deg": rotation_angle_deg(result.rotation, truth.rotation),
        "executed_from_truth_m": float(np.linalg.norm(np.asarray(executed.position) - truth.position)),
        "executed_from_truth_deg": rotation_angle_deg(executed.rotation, truth.rotation),
        "executed_to_target_object_m": stages.target_part_distance(ctx.hand, None, scene_field.featured, executed),
        "outcome": lifted.outcome, "success": bool(lifted.success),
        "steps_run": int(result.steps_run), "seconds": time.perf_counter() - t0,
    }
