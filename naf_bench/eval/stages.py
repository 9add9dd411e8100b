"""One trial as named stages: sense -> features -> field -> transfer -> select -> lift -> record.

Each stage is a function from the previous stage's output (a small frozen
dataclass) to its own, and delegates to the package that owns the work:

=========  ================================================  ==================
stage      does                                              owner
=========  ================================================  ==================
sense      sample, settle and observe the task's scene       naf_bench.sensing
features   backbone features carried onto the cloud          naf_bench.features
field      the method's feature field around the scene       the method (fields)
transfer   optimise the hand towards the demo (Eq. 6-7)      the method (optim)
select     the lowest-energy restart the arm can reach       naf_bench.lift
lift       execute the grasp with the arm and judge it       naf_bench.lift
record     the trial's :class:`TrialRecord`                  naf_bench.eval.records
=========  ================================================  ==================

Every output carries the wall time of its stage in ``seconds`` (s); world
frame, z up, metres throughout (see DESIGN.md section 2).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.eval.records import (
    AblationSetting,
    GraspRecord,
    OptimisationRecord,
    TrialRecord,
    row_config_hash,
    software_versions,
)
from naf_bench.fields.baked import BakedField, baked
from naf_bench.objects.parts import PART_NAMES

if TYPE_CHECKING:
    from naf_bench.eval.demos import Demo
    from naf_bench.eval.experiments import Row
    from naf_bench.features.backproject import SceneFeatures
    from naf_bench.hand.model import HandModel
    from naf_bench.lift.protocol import LiftResult, LiftTest
    from naf_bench.methods import Method
    from naf_bench.optim.transfer import OptimResult
    from naf_bench.scene.world import Scene
    from naf_bench.sensing.observe import Observation


@dataclass(frozen=True)
class RowContext:
    """Everything the trials of one (row, method) share; made once by :func:`naf_bench.eval.trials.prepare_row`."""

    row: Row
    method: Method
    cfg: BenchConfig
    device: str
    """Torch device of the fields and the optimisation."""
    backbone: object
    """The feature backbone (:class:`naf_bench.features.backbones.Backbone`)."""
    hand: HandModel
    demo: Demo
    pretrained: object
    """What the field learnt from the row's pre-training scenes (None for fields that learn nothing)."""
    demo_features: torch.Tensor
    """(1, Q, C) the demo hand's query-point features in the demo scene's field."""
    prepare_s: dict
    """Seconds spent preparing, by step."""
    demo_distances: torch.Tensor | None = None
    """(1, Q) distances (m) of the demo hand's query points to the demo scene's cloud (the free-space term's
    reference, :func:`naf_bench.optim.transfer.demo_distances`)."""


# -- stage inputs and outputs ------------------------------------------------------------


@dataclass(frozen=True)
class SceneRequest:
    """Which scene to sense: a task and the seed that draws its drop poses, depth noise and backbone noise."""

    task: str
    seed: int


@dataclass(frozen=True)
class SensedScene:
    """The settled scene as the four cameras saw it (clouds in the world frame, m)."""

    request: SceneRequest
    observation: Observation
    seconds: float

    @property
    def scene(self) -> Scene:
        """The settled scene (object rest poses), the one the lift test starts from."""
        return self.observation.scene


@dataclass(frozen=True)
class FeaturedScene:
    """The sensed scene's object cloud with a backbone feature on every point."""

    sensed: SensedScene
    features: SceneFeatures
    """Points (N, 3) world frame (m) with per-view and fused features (N, C)."""
    seconds: float


@dataclass(frozen=True)
class SceneField:
    """The method's differentiable feature field around one featured scene."""

    featured: FeaturedScene
    field: Callable[[torch.Tensor], torch.Tensor]
    """World points (B, N, 3) float32 (m) -> features (B, N, C)."""
    seconds: float


@dataclass(frozen=True)
class TransferredGrasp:
    """The hand optimised in the scene's field towards the demo's features; the lowest-energy restart wins."""

    result: OptimResult
    """Palm pose (world frame, m) and 22 joints (rad) of the winner, and every restart's energies."""
    seconds: float


@dataclass(frozen=True)
class SelectedGrasp:
    """The restart to execute, and the lift test (arm, hand and settled scene) that will execute it."""

    result: OptimResult
    lowest_energy_restart: int
    """The restart that won the optimisation (before any reachability check)."""
    reachability_by_restart: list[dict] | None
    """Restarts checked, lowest energy first: restart, energy, the arm's reach of each pose; None if not checked."""
    lift_test: LiftTest
    seconds: float


@dataclass(frozen=True)
class LiftedGrasp:
    """What the lift test measured of the executed grasp."""

    result: LiftResult
    seconds: float


# -- the stages ---------------------------------------------------------------------------


def sense(request: SceneRequest, cfg: BenchConfig) -> SensedScene:
    """Sample the task's settled scene and observe it (:func:`naf_bench.sensing.observe.observe`)."""
    from naf_bench.scene.tasks import TASKS
    from naf_bench.sensing.observe import observe

    t0 = time.perf_counter()
    observation = observe(TASKS.get(request.task), request.seed, cfg, cache=True)  # sensed once per machine
    return SensedScene(request, observation, time.perf_counter() - t0)


def features(sensed: SensedScene, backbone, cfg: BenchConfig) -> FeaturedScene:
    """Per-point backbone features of the sensed cloud (:mod:`naf_bench.features.backproject`)."""
    from naf_bench.features.backproject import feature_rng, observation_features

    t0 = time.perf_counter()
    feats = observation_features(sensed.observation, backbone, cfg.features, feature_rng(sensed.request.seed))
    return FeaturedScene(sensed, feats, time.perf_counter() - t0)


def field(featured: FeaturedScene, method: Method, pretrained, cfg: BenchConfig, device: str = "cpu",
          bake: bool = True) -> SceneField:
    """The method's field around the scene (``method.build_field``), using what it pre-trained; with ``bake`` and
    ``fields.bake.enabled`` (the default) wrapped so the optimiser reads it from lazily baked grids
    (:mod:`naf_bench.fields.baked`), whatever the kind."""
    t0 = time.perf_counter()
    built = method.build_field(featured.features, cfg, pretrained, device)
    if bake:
        built = baked(built, cfg.fields.bake)
    return SceneField(featured, built, time.perf_counter() - t0)


def transfer(scene_field: SceneField, ctx: RowContext) -> TransferredGrasp:
    """Optimise the hand in the field towards the demo's features (``method.transfer``, :mod:`naf_bench.optim`);
    the restarts are drawn from a torch generator seeded with the scene's seed."""
    featured = scene_field.featured
    t0 = time.perf_counter()
    generator = torch.Generator().manual_seed(int(featured.sensed.request.seed))
    truth = {"ground_truth": ground_truth(featured.sensed, ctx)} if getattr(ctx.method, "uses_ground_truth", False) else {}
    result = ctx.method.transfer(ctx.hand, scene_field.field, ctx.demo_features, featured.features.points, ctx.cfg, generator,
                                 demo_grasp=ctx.demo.grasp, demo_distances=ctx.demo_distances, **truth)
    return TransferredGrasp(result, time.perf_counter() - t0)


def ground_truth(sensed: SensedScene, ctx: RowContext):
    """The :class:`naf_bench.methods.GroundTruth` of a trial (settled test scene, demo, settled demo scene): given only
    to methods with ``uses_ground_truth`` (the oracle)."""
    from naf_bench.methods import GroundTruth
    from naf_bench.scene.tasks import scene_for

    return GroundTruth(sensed.scene, ctx.demo, scene_for(ctx.demo.task, ctx.demo.seed, ctx.cfg.world))


def select(transferred: TransferredGrasp, sensed: SensedScene, ctx: RowContext) -> SelectedGrasp:
    """Set up the lift test in the sensed scene and, with ``optim.reachable_restart``, pick the lowest-energy
    restart the arm reaches (:meth:`naf_bench.lift.protocol.LiftTest.reachability`). A method with
    ``selects_by_lift`` (the oracle) gets the first reachable restart that the lift test lifts."""
    from naf_bench.lift.protocol import LiftTest

    t0 = time.perf_counter()
    scene = sensed.scene
    test = LiftTest(scene, scene.target, ctx.demo.target_parts, ctx.cfg)
    result, checked = transferred.result, None
    if ctx.cfg.optim.reachable_restart:
        result, checked = choose_reachable(ctx.hand, transferred.result, test, getattr(ctx.method, "restart", None),
                                           screen_by_lift=getattr(ctx.method, "selects_by_lift", False))
    return SelectedGrasp(result, transferred.result.best_restart, checked, test, time.perf_counter() - t0)


def lift(selected: SelectedGrasp, sensed: SensedScene, record_mcap: Path | None = None) -> LiftedGrasp:
    """Execute the selected grasp with the arm (:meth:`naf_bench.lift.protocol.LiftTest.run`); with
    ``record_mcap``, also write an MCAP recording of it (joint states, object poses, the sensed cloud)."""
    from naf_bench.lift.protocol import Grasp

    t0 = time.perf_counter()
    recording = None
    if record_mcap is not None:
        from naf_bench.eval.recording import TrialRecording
        from naf_bench.hand.constants import HAND_JOINTS
        from naf_bench.robot.model import ARM_JOINTS

        recording = TrialRecording(joint_names=list(ARM_JOINTS + HAND_JOINTS))
        cloud = sensed.observation.cloud
        recording.cloud_points, recording.cloud_colors = cloud.points, cloud.colors
    opt = selected.result
    result = selected.lift_test.run(Grasp(opt.position, opt.rotation, opt.joints), recording=recording)
    if recording is not None:
        recording.write(record_mcap)
    return LiftedGrasp(result, time.perf_counter() - t0)


def record(ctx: RowContext, featured: FeaturedScene, scene_field: SceneField, transferred: TransferredGrasp,
           query_to_target_part_m: float | None, selected: SelectedGrasp | None = None, lifted: LiftedGrasp | None = None,
           ablation: AblationSetting | None = None) -> TrialRecord:
    """The trial's record (:class:`naf_bench.eval.records.TrialRecord`): the executed grasp (the selected restart,
    else the transferred winner), the stages' seconds and, if the grasp was lifted, what the lift test measured."""
    opt = selected.result if selected is not None else transferred.result
    timings: dict = {"sense": featured.sensed.seconds, "features": featured.seconds, "field": scene_field.seconds,
                     "optimise": transferred.seconds}
    if isinstance(scene_field.field, BakedField):  # baking happens inside the optimisation, as queries reach new nodes
        timings["optimise_detail"] = {"bake": scene_field.field.bake_s}
    if selected is not None:
        timings["select"] = selected.seconds
    if lifted is not None:
        timings["lift"] = lifted.seconds
        timings["lift_detail"] = lifted.result.timings_s
    row, cfg = ctx.row, ctx.cfg
    optimisation = OptimisationRecord(
        energy=opt.energy, terms=opt.terms, restart_energies=opt.restart_energies, best_restart=opt.best_restart,
        lowest_energy_restart=transferred.result.best_restart,
        reachability_by_restart=selected.reachability_by_restart if selected is not None else None,
        palm_trajectory=[p[opt.best_restart, :3] for p in opt.trajectory], feature_scale=float(getattr(opt, "feature_scale", 1.0)),
        field_evaluation=field_evaluation(scene_field.field), steps_run=int(getattr(opt, "steps_run", 0)) or None)
    return TrialRecord(
        row=row.name, table=row.table, method=ctx.method.name, seed=int(featured.sensed.request.seed),
        test_task=featured.sensed.request.task, demo=ctx.demo.name, target=featured.sensed.scene.target,
        target_parts=tuple(ctx.demo.target_parts), pretrain=tuple(str(r) for r in row.pretrain),
        backbone=cfg.features.backbone, grasp=GraspRecord(opt.position, opt.rotation, opt.joints),
        optimisation=optimisation, query_to_target_part_m=query_to_target_part_m, scene_points=len(featured.features),
        versions=software_versions(), config_hash=row_config_hash(cfg, row), config=cfg,
        torch_threads=torch.get_num_threads(), timings_s=timings,
        lift=lifted.result if lifted is not None else None, ablation=ablation)


# -- helpers of the stages -------------------------------------------------------------------


def field_evaluation(built) -> dict:
    """How the optimiser read the field: ``{"path": "exact"}``, or ``"baked"`` with what baking did (nodes baked
    and query points answered, per level: :meth:`naf_bench.fields.baked.BakedField.stats`; its seconds go with the
    record's timings, ``optimise_detail``)."""
    if not isinstance(built, BakedField):
        return {"path": "exact"}
    stats = built.stats()
    return {"path": "baked", "nodes": stats["nodes"], "queries": stats["queries"]}


def choose_reachable(hand, opt, test, restart=None, screen_by_lift: bool = False) -> tuple[object, list[dict]]:
    """The lowest-energy restart whose poses the arm reaches (``optim.reachable_restart``), and what was checked.

    Restarts are tried lowest energy first and the first reachable one wins; if none is, the lowest-energy restart
    stays the winner (and the lift test will record it as unreachable). ``restart(hand, opt, index)`` makes restart
    ``index`` the winner (default :func:`naf_bench.optim.transfer.select_restart`; a method may keep exact grasps).
    With ``screen_by_lift`` (a ceiling only) every reachable restart is also lift-tested, and the first that succeeds
    wins; if none does, the first reachable one. Each check then records the ``outcome`` too.
    """
    from naf_bench.lift.protocol import Grasp, reachable
    from naf_bench.optim.transfer import restarts_by_energy, select_restart

    restart = select_restart if restart is None else restart
    checked, first_reachable = [], None
    for index in restarts_by_energy(opt):
        candidate = restart(hand, opt, index)
        grasp = Grasp(candidate.position, candidate.rotation, candidate.joints)
        reasons = test.reachability(grasp)
        checked.append({"restart": index, "energy": candidate.energy, "reachability": reasons})
        if not reachable(reasons):
            continue
        if not screen_by_lift:
            return candidate, checked
        first_reachable = candidate if first_reachable is None else first_reachable
        checked[-1]["outcome"] = outcome = test.run(grasp).outcome
        if outcome == "success":
            return candidate, checked
    return (first_reachable if first_reachable is not None else opt), checked


def target_part_distance(hand: HandModel, target_parts, featured: FeaturedScene, opt: OptimResult) -> float | None:
    """Mean distance (m) from the hand's query points (pose of ``opt``) to the nearest test-cloud point on
    ``target_parts`` of the scene's target object (the paper's ablation metric, Fig. 6; ``target_parts`` None: any
    point of the target object); None if the cloud shows no such point."""
    scene, feats = featured.sensed.scene, featured.features
    target_id = scene.object_index(scene.target) if scene.target else None
    wanted = (np.ones(len(feats.part_ids), dtype=bool) if target_parts is None
              else np.isin(feats.part_ids, [PART_NAMES.index(p) for p in target_parts]))
    if target_id is not None:
        wanted &= feats.object_ids == target_id
    if not wanted.any():
        return None
    with torch.no_grad():
        q = hand.query_points(hand.forward(opt.params[None].to(hand.dtype)))[0]
        d = torch.cdist(q.float(), torch.as_tensor(feats.points[wanted], dtype=torch.float32)).min(dim=1).values
    return float(d.mean())


@dataclass(frozen=True)
class LiftFree:
    """A trial's stages up to the optimised hand, and its lift-free score (the paper's Fig. 6 metric)."""

    sensed: SensedScene
    featured: FeaturedScene
    scene_field: SceneField
    transferred: TransferredGrasp
    distance_m: float | None
    """Mean distance (m) from the winning hand's query points to the demo's target part in the test cloud."""

    def record(self, ctx: RowContext, ablation: AblationSetting | None = None) -> TrialRecord:
        """The lift-free trial's record (no grasp selected, nothing lifted)."""
        return record(ctx, self.featured, self.scene_field, self.transferred, self.distance_m, ablation=ablation)


def lift_free(ctx: RowContext, seed: int) -> LiftFree:
    """Sense the row's test scene ``seed``, featurise it, build the field, transfer the demo grasp, and score it."""
    sensed = sense(SceneRequest(ctx.row.test, int(seed)), ctx.cfg)
    featured = features(sensed, ctx.backbone, ctx.cfg)
    scene_field = field(featured, ctx.method, ctx.pretrained, ctx.cfg, ctx.device)
    transferred = transfer(scene_field, ctx)
    distance = target_part_distance(ctx.hand, ctx.demo.target_parts, featured, transferred.result)
    return LiftFree(sensed, featured, scene_field, transferred, distance)
