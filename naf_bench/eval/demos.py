"""The one-shot demos: synthesis (``naf-bench make-demos``), storage in ``tasks/demos/``, and replay (``naf-bench lift``).

A demo is found, never typed in: hands are optimised against the demo
object's geometry (:mod:`naf_bench.optim.synthesis`) and the candidates are
executed by the lift test, lowest energy first, until one succeeds on the
demo's own scene. Among the first few that pass with most of their contacts
on the part, the one that most often still passes with its palm moved 1 cm or
turned 5 deg (:mod:`naf_bench.eval.robustness`) is written, with the record of
its lift, its perturbation success rate and its on-part contact share.
"""

from __future__ import annotations

import dataclasses
import json
import time
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np
import torch

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.experiments import DemoSpec, load_experiments
from naf_bench.eval.records import software_versions
from naf_bench.eval.robustness import PerturbedRuns, RunGrasp, margin_perturbations, run_perturbed
from naf_bench.paths import DEMOS_DIR
from naf_bench.io import atomic_write_bytes, atomic_write_json, atomic_write_png
from naf_bench.lift.protocol import Grasp, LiftResult, LiftTest
from naf_bench.scene.tasks import TASKS, scene_for
from naf_bench.scene.world import Scene
from naf_bench.optim.config import SynthesisConfig
from naf_bench.optim.synthesis import SynthesisSurface

DEMO_DIR = DEMOS_DIR


@dataclass(frozen=True)
class Demo:
    """A stored demo: its scene (task, seed), target object and parts, and the grasp that passed the lift test."""

    name: str
    task: str
    seed: int
    target: str
    target_parts: tuple[str, ...]
    grasp: Grasp
    data: dict
    """The whole stored record (synthesis energies, the lift measures)."""


def demo_path(name: str, folder: Path = DEMO_DIR) -> Path:
    return Path(folder) / f"{name}.json"


def load_demo(name: str, folder: Path = DEMO_DIR) -> Demo:
    """A committed demo; a missing one names the valid demos and how to make it."""
    spec = load_experiments().demo(name)
    path = demo_path(name, folder)
    if not path.is_file():
        raise NafBenchError(f"demo {name!r} has not been synthesised ({path} is missing): run `naf-bench make-demos --only {name}`")
    try:
        data = json.loads(path.read_text())
        grasp = Grasp.from_dict(data["grasp"])
        return Demo(data["name"], data["task"], int(data["seed"]), data["target"], tuple(data["target_parts"]), grasp, data)
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise NafBenchError(f"demo file {path} is malformed ({exc}); regenerate it with `naf-bench make-demos --only {spec.name}`") from None


def _target_name(spec: DemoSpec, scene: Scene) -> str:
    target = spec.target or scene.target
    if target is None:
        raise NafBenchError(f"demo {spec.name!r}: task {spec.task!r} has no target object; set `target` in its [[demo]] entry")
    return target


@dataclass(frozen=True)
class Candidate:
    """A synthesised hand to try as the demo, and where it came from."""

    grasp: Grasp
    info: dict
    """Its origin for the record: {"round", "candidate", "energy", "terms"} (energy dimensionless, terms m)."""

    @property
    def label(self) -> str:
        return f"round {self.info.get('round')} candidate {self.info.get('candidate')} (energy {self.info.get('energy', float('nan')):.4f})"


def on_part_share(result: LiftResult) -> float:
    """Fraction (0-1) of the hand-target contacts of a lift test that lie on the demo's parts; 0 without contacts."""
    total = result.measures.get("contacts_total", 0)
    return result.measures.get("contacts_on_target_parts", 0) / total if total else 0.0


@dataclass
class Selection:
    """The outcome of :func:`select_most_robust`: the chosen candidate (None if none qualified) and what was compared."""

    chosen: Candidate | None
    lift: LiftResult | None
    """The chosen candidate's unperturbed lift test."""
    robustness: PerturbedRuns | None
    """The chosen candidate's runs under the perturbations (complete)."""
    compared: list[dict]
    """One entry per candidate that lifted: its origin, on-part share and perturbation counts (or why rejected)."""
    tried: list[str]
    """The unperturbed outcome of every candidate tried, in order."""


def select_most_robust(candidates: Iterable[Candidate], run: RunGrasp, syn_cfg: SynthesisConfig,
                       log: Callable[[str], None] = print) -> Selection:
    """Among the candidates that succeed unperturbed with at least ``syn_cfg.min_on_part_share`` of their contacts
    on the part, the one with the most successes under the margin perturbations (ties: the earlier one).

    ``candidates`` is consumed lazily: it stops after ``syn_cfg.robust_candidates`` qualified candidates or a
    perfect score. A candidate is dropped from its perturbations as soon as it can no longer beat the best.
    """
    perturbed = margin_perturbations(syn_cfg.perturbation_seed, syn_cfg.robust_perturbations, syn_cfg.robust_offset_m,
                                     syn_cfg.robust_angle_deg)
    chosen, chosen_lift, chosen_runs = None, None, None
    compared, tried = [], []
    qualified = 0
    for cand in candidates:
        result = run(cand.grasp)
        tried.append(result.outcome)
        log(f"    {cand.label} -> {result.outcome} {result.reason}")
        if not result.success:
            continue
        share = on_part_share(result)
        if share < syn_cfg.min_on_part_share:
            compared.append({**cand.info, "on_part_share": share,
                             "rejected": f"on-part contact share {share:.2f} < {syn_cfg.min_on_part_share:.2f}"})
            log(f"      rejected: {compared[-1]['rejected']}")
            continue
        qualified += 1
        runs = run_perturbed(run, cand.grasp, perturbed, must_exceed=None if chosen_runs is None else chosen_runs.successes)
        compared.append({**cand.info, "on_part_share": share, **runs.summary()})
        log(f"      on-part share {share:.2f}; perturbed: {runs.successes}/{runs.trials}"
            + ("" if runs.complete else f" (stopped: cannot beat {chosen_runs.successes}/{len(perturbed)})"))
        if chosen_runs is None or runs.successes > chosen_runs.successes:
            chosen, chosen_lift, chosen_runs = cand, result, runs
        if qualified >= syn_cfg.robust_candidates or chosen_runs.successes == len(perturbed):
            break
    return Selection(chosen, chosen_lift, chosen_runs, compared, tried)


def palm_tilt_deg(rotation: np.ndarray) -> float:
    """Angle of the palm normal (the palm's -y axis; ``rotation``'s columns are the palm axes in the world) from
    straight down (degrees)."""
    return float(np.degrees(np.arccos(np.clip(rotation[2, 1], -1.0, 1.0))))


def _synthesised_candidates(hand, surface, syn_cfg: SynthesisConfig, generator: torch.Generator,
                            log: Callable[[str], None]) -> Iterator[Candidate]:
    """Rounds of optimised hands, the ``candidates_per_round`` lowest-energy ones of each, optimised only when needed."""
    from naf_bench.optim.synthesis import synthesise_candidates

    for round_index in range(syn_cfg.rounds):
        t0 = time.perf_counter()
        optimised = synthesise_candidates(hand, surface, syn_cfg, generator)
        log(f"  round {round_index + 1}: optimised {len(optimised)} hands in {time.perf_counter() - t0:.1f} s")
        for k, cand in enumerate(optimised[: syn_cfg.candidates_per_round]):
            tilt = palm_tilt_deg(cand.rotation)
            if tilt > syn_cfg.max_palm_tilt_deg + 0.5:  # a top grasp only (half a degree for rounding)
                log(f"    round {round_index + 1} candidate {k + 1}: palm tilted {tilt:.0f} deg > {syn_cfg.max_palm_tilt_deg:.0f}, skipped")
                continue
            yield Candidate(Grasp(cand.position, cand.rotation, cand.joints),
                            {"round": round_index + 1, "candidate": k + 1, "energy": cand.energy, "terms": cand.terms,
                             "palm_tilt_deg": tilt})


def demo_synthesis_config(spec: DemoSpec, cfg: BenchConfig, keep: Iterable[str] = ()) -> SynthesisConfig:
    """The synthesis settings of one demo: ``cfg.synthesis`` with the demo's own ``synthesis`` entries
    (experiments/paper.toml) in place of the defaults, except the fields named in ``keep`` (those set on the
    command line, which win)."""
    hints = typing.get_type_hints(SynthesisConfig)
    keep = set(keep)
    return dataclasses.replace(cfg.synthesis, **{k: hints[k](v) for k, v in spec.synthesis.items() if k not in keep})


def synthesise_demo(spec: DemoSpec, cfg: BenchConfig, log: Callable[[str], None] = print,
                    keep: Iterable[str] = ()) -> tuple[dict | None, LiftTest]:
    """Search for grasps on the demo's part that pass the lift test and keep the most robust (see
    :func:`select_most_robust`); the stored record, or None. ``keep``: as :func:`demo_synthesis_config`."""
    from naf_bench.hand.model import hand_model_for

    keep = set(keep)
    syn_cfg = demo_synthesis_config(spec, cfg, keep)
    own = {k: v for k, v in spec.synthesis.items() if k not in keep}
    if own:
        log(f"  its own synthesis settings (experiments/paper.toml): {', '.join(f'{k}={v:g}' for k, v in own.items())}")
    scene = scene_for(spec.task, spec.seed, cfg.world)
    target = _target_name(spec, scene)
    lift = LiftTest(scene, target, spec.target_parts, cfg)
    rng = np.random.default_rng(spec.seed)
    try:
        surface = SynthesisSurface.sample(scene, target, spec.target_parts, rng)
    except ValueError as err:
        raise NafBenchError(f"demo {spec.name!r}: {err}") from None
    hand = hand_model_for(cfg)
    generator = torch.Generator().manual_seed(spec.seed)
    candidates = _synthesised_candidates(hand, surface, syn_cfg, generator, log)
    sel = select_most_robust(candidates, lift.run, syn_cfg, log)
    if sel.chosen is None:
        return None, lift
    record = {
        "name": spec.name,
        "task": spec.task,
        "seed": spec.seed,
        "target": target,
        "target_parts": list(spec.target_parts),
        "grasp": sel.chosen.grasp.to_dict(),
        "perturbation_success_rate": sel.robustness.success_rate,
        "on_part_contact_share": on_part_share(sel.lift),
        "robustness": {"perturbation_seed": syn_cfg.perturbation_seed, "per_kind": syn_cfg.robust_perturbations,
                       "offset_m": syn_cfg.robust_offset_m, "angle_deg": syn_cfg.robust_angle_deg,
                       **sel.robustness.summary()},
        "synthesis": {**sel.chosen.info, "outcomes_tried": sel.tried, "compared": sel.compared,
                      "settings": dataclasses.asdict(syn_cfg)},
        "lift": sel.lift.to_dict(),
        "versions": software_versions(),
    }
    return record, lift


def make_demos(names: list[str] | None, cfg: BenchConfig, folder: Path = DEMO_DIR, log: Callable[[str], None] = print,
               keep: Iterable[str] = ()) -> dict[str, bool]:
    """Synthesise the named demos (default: all) and write ``<name>.json`` and ``<name>.png``; name -> found.
    ``keep``: synthesis fields of ``cfg`` that win over each demo's own (see :func:`demo_synthesis_config`)."""
    from naf_bench.eval.pictures import demo_picture  # not at the top: eval.pictures imports this module

    experiments = load_experiments()
    specs = [experiments.demo(n) for n in names] if names else list(experiments.demos)
    for spec in specs:  # validate every task before the slow work
        TASKS.get(spec.task)
    Path(folder).mkdir(parents=True, exist_ok=True)
    found = {}
    for spec in specs:
        log(f"demo {spec.name}: task {spec.task} seed {spec.seed}, parts {', '.join(spec.target_parts)}")
        record, lift = synthesise_demo(spec, cfg, log, keep)
        found[spec.name] = record is not None
        if record is None:
            log(f"  {spec.name}: no candidate passed the lift test; nothing written")
            continue
        atomic_write_json(demo_path(spec.name, folder), record)
        grasp = Grasp.from_dict(record["grasp"])
        lift.pose_kinematically(grasp)  # the picture looks at the target's rest pose, not where a last run left it
        atomic_write_bytes(Path(folder) / f"{spec.name}.png", demo_picture(lift, grasp, f"demo {spec.name}: {', '.join(spec.target_parts)}"))
        rate, share = record["perturbation_success_rate"], record["on_part_contact_share"]
        log(f"  {spec.name}: passed; {record['robustness']['successes']}/{record['robustness']['trials']} perturbed "
            f"successes ({rate:.0%}), {share:.0%} of contacts on the part; wrote {demo_path(spec.name, folder)}")
    return found


def replay_demo(name: str, cfg: BenchConfig, seed: int | None = None, record_path: Path | None = None) -> LiftResult:
    """Execute a stored demo grasp in its scene (or the scene of another ``seed``); optionally record it as MCAP
    (``record_path``) with a picture of the final state beside it (same name, ``.png``)."""
    from naf_bench.eval.recording import TrialRecording
    from naf_bench.hand.constants import HAND_JOINTS
    from naf_bench.robot.model import ARM_JOINTS

    demo = load_demo(name)
    scene = scene_for(demo.task, demo.seed if seed is None else seed, cfg.world)
    lift = LiftTest(scene, demo.target, demo.target_parts, cfg)
    recording = TrialRecording(joint_names=list(ARM_JOINTS + HAND_JOINTS)) if record_path is not None else None
    result = lift.run(demo.grasp, recording=recording)
    if recording is not None:
        from naf_bench.robot.figures import render_free_camera
        from naf_bench.sensing.observe import observe

        # the final state (end of the hold) as a picture beside the recording
        end = lift.world.data.xpos[lift.world.model.body(demo.target).id].copy()
        image = render_free_camera(lift.world.model, lift.world.data, lookat=end, distance_m=0.8, azimuth_deg=60,
                                   elevation_deg=-20, width_px=640, height_px=480)
        atomic_write_png(Path(record_path).with_suffix(".png"), image)
        obs = observe(TASKS.get(demo.task), demo.seed if seed is None else seed, cfg)
        recording.cloud_points, recording.cloud_colors = obs.cloud.points, obs.cloud.colors
        recording.write(record_path)
    return result


def field_demo(task: str, demo: str | None = None):
    """The demo whose energy ``naf-bench field`` slices in ``task``'s field, as a :class:`naf_bench.fields.show.DemoHand`:
    ``demo`` by name, or by default the demo of the first row testing ``task``, else a demo made in ``task``; None when
    ``demo`` is "none" or no such demo has been synthesised."""
    from naf_bench.fields.show import DemoHand

    if demo is not None and demo.lower() == "none":
        return None
    if demo is None:
        exp = load_experiments()
        names = [r.demo for r in exp.rows_for_test(task)] + [d.name for d in exp.demos if d.task == task]
        names = [n for n in names if demo_path(n).is_file()]
        if not names:
            return None
        demo = names[0]
    d = load_demo(demo)
    return DemoHand(d.name, TASKS.get(d.task), d.seed, d.grasp.position, d.grasp.rotation, d.grasp.joints)
