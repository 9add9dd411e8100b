"""A grasp's margin: how often it still succeeds when the palm is moved or turned a little.

A perturbation moves the palm by an exact distance in a random direction, or
turns it by an exact angle about a random axis through the palm origin (both
world frame); the fingers keep their joints. Directions come from a numpy
Generator seeded by ``SynthesisConfig.perturbation_seed``: the position
directions first, then the rotation axes, reused at every magnitude, so the
same demo always meets the same perturbations and ``naf-bench robustness`` at
``robust_offset_m`` / ``robust_angle_deg`` repeats what ``naf-bench make-demos``
measured when choosing the demo.

``naf-bench robustness`` sweeps :data:`POSITION_LEVELS_M` and
:data:`ROTATION_LEVELS_DEG` and writes ``<demo>.json`` (per-level counts and
outcomes) and ``<demo>.png`` (success against perturbation, Wilson 95%
intervals).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.eval.metrics import format_rate, wilson_interval
from naf_bench.lift.protocol import Grasp, LiftResult
from naf_bench.paths import PROJECT_ROOT

POSITION_LEVELS_M = (0.005, 0.01, 0.02)
"""Palm offsets of the sweep (m)."""
ROTATION_LEVELS_DEG = (5.0, 10.0)
"""Palm rotations of the sweep (degrees)."""
ROBUSTNESS_DIR = PROJECT_ROOT / "results" / "figures" / "robustness"
"""Default output folder of ``naf-bench robustness``."""
KINDS = ("position", "rotation")
"""Perturbation kinds: palm offset (magnitude in m), palm rotation (magnitude in degrees)."""

RunGrasp = Callable[[Grasp], LiftResult]
"""Executes one grasp and judges it (``LiftTest.run``, or a stand-in in tests)."""


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """3x3 rotation by ``angle_rad`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1.0 - np.cos(angle_rad)) * (k @ k)


@dataclass(frozen=True)
class Perturbation:
    """A palm offset (``kind`` "position", ``magnitude`` in m) or a palm rotation (``kind`` "rotation", ``magnitude``
    in degrees) along or about a unit ``direction`` in the world frame."""

    kind: str
    magnitude: float
    direction: np.ndarray

    def apply(self, grasp: Grasp) -> Grasp:
        """``grasp`` with its palm moved (position) or turned about the palm origin (rotation); joints unchanged."""
        if self.kind == "position":
            return Grasp(grasp.position + self.magnitude * self.direction, grasp.rotation, grasp.joints)
        turn = rotation_about(self.direction, np.radians(self.magnitude))
        return Grasp(grasp.position, turn @ grasp.rotation, grasp.joints)


def perturbation_directions(seed: int, count: int) -> dict[str, np.ndarray]:
    """Unit vectors (count, 3) per kind from ``np.random.default_rng(seed)``: offset directions, then rotation axes."""
    rng = np.random.default_rng(seed)
    out = {}
    for kind in KINDS:
        v = rng.normal(size=(count, 3))
        out[kind] = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


def perturbations(seed: int, count: int, kind: str, magnitude: float) -> list[Perturbation]:
    """``count`` perturbations of one kind and exact ``magnitude`` (m for position, degrees for rotation)."""
    if kind not in KINDS:
        raise NafBenchError(f"unknown perturbation kind {kind!r}; valid kinds: {', '.join(KINDS)}")
    return [Perturbation(kind, float(magnitude), d) for d in perturbation_directions(seed, count)[kind]]


def margin_perturbations(seed: int, count: int, offset_m: float, angle_deg: float) -> list[Perturbation]:
    """The demo check: ``count`` palm offsets of ``offset_m`` (m), then ``count`` rotations of ``angle_deg`` (deg)."""
    return perturbations(seed, count, "position", offset_m) + perturbations(seed, count, "rotation", angle_deg)


@dataclass
class PerturbedRuns:
    """Outcomes of a grasp under a list of perturbations (possibly stopped early)."""

    planned: int
    """Perturbations planned."""
    outcomes: list[str] = field(default_factory=list)
    """Outcome of each perturbation run so far, in order."""
    kinds: list[str] = field(default_factory=list)
    """Kind of each perturbation run so far."""

    @property
    def trials(self) -> int:
        return len(self.outcomes)

    @property
    def successes(self) -> int:
        return sum(o == "success" for o in self.outcomes)

    @property
    def complete(self) -> bool:
        return self.trials == self.planned

    @property
    def success_rate(self) -> float:
        return self.successes / self.trials if self.trials else 0.0

    def summary(self) -> dict:
        """JSON form: totals and, per kind, trials, successes and outcome counts."""
        per_kind = {}
        for kind in dict.fromkeys(self.kinds):
            outs = [o for o, k in zip(self.outcomes, self.kinds) if k == kind]
            per_kind[kind] = {"trials": len(outs), "successes": outs.count("success"), "outcomes": dict(Counter(outs))}
        return {"trials": self.trials, "successes": self.successes, "success_rate": self.success_rate,
                "complete": self.complete, "by_kind": per_kind}


def run_perturbed(run: RunGrasp, grasp: Grasp, perturbed: Sequence[Perturbation], must_exceed: int | None = None) -> PerturbedRuns:
    """Run ``grasp`` under each perturbation; with ``must_exceed``, stop as soon as the successes can no longer
    exceed it (the result is then incomplete)."""
    runs = PerturbedRuns(len(perturbed))
    for k, p in enumerate(perturbed):
        if must_exceed is not None and runs.successes + (len(perturbed) - k) <= must_exceed:
            break
        runs.outcomes.append(run(p.apply(grasp)).outcome)
        runs.kinds.append(p.kind)
    return runs


# -- the sweep ---------------------------------------------------------------------------------------------------


def sweep_levels() -> list[tuple[str, float]]:
    """(kind, magnitude) of every level of the sweep, position first."""
    return [("position", m) for m in POSITION_LEVELS_M] + [("rotation", a) for a in ROTATION_LEVELS_DEG]


def robustness_sweep(run: RunGrasp, grasp: Grasp, count: int, seed: int, log: Callable[[str], None] = print) -> list[dict]:
    """Every sweep level: {"kind", "magnitude", "unit", "trials", "successes", "wilson_95", "outcomes", "runs"}."""
    levels = []
    for kind, magnitude in sweep_levels():
        runs = []
        for p in perturbations(seed, count, kind, magnitude):
            result = run(p.apply(grasp))
            runs.append({"direction": p.direction.tolist(), "outcome": result.outcome, "reason": result.reason})
        successes = sum(r["outcome"] == "success" for r in runs)
        unit = "m" if kind == "position" else "deg"
        levels.append({"kind": kind, "magnitude": magnitude, "unit": unit, "trials": count, "successes": successes,
                       "wilson_95": list(wilson_interval(successes, count)),
                       "outcomes": dict(Counter(r["outcome"] for r in runs)), "runs": runs})
        log(f"  {kind} {magnitude:g} {unit}: {format_rate(successes, count)} {dict(Counter(r['outcome'] for r in runs))}")
    return levels


def demo_sweep(name: str, cfg: BenchConfig, count: int, log: Callable[[str], None] = print) -> dict:
    """The sweep of a committed demo in its own scene, with the unperturbed run beside it (JSON form)."""
    from naf_bench.eval.demos import load_demo
    from naf_bench.eval.records import software_versions
    from naf_bench.lift.protocol import LiftTest
    from naf_bench.scene.tasks import scene_for

    demo = load_demo(name)
    lift = LiftTest(scene_for(demo.task, demo.seed, cfg.world), demo.target, demo.target_parts, cfg)
    seed = cfg.synthesis.perturbation_seed
    unperturbed = lift.run(demo.grasp)
    log(f"demo {name}: unperturbed {unperturbed.outcome}; {count} perturbations per level, seed {seed}")
    return {"demo": name, "task": demo.task, "seed": demo.seed, "target": demo.target, "target_parts": list(demo.target_parts),
            "perturbation_seed": seed, "perturbations_per_level": count,
            "unperturbed": {"outcome": unperturbed.outcome, "reason": unperturbed.reason},
            "levels": robustness_sweep(lift.run, demo.grasp, count, seed, log), "versions": software_versions()}


def sweep_figure(sweeps: Sequence[dict], title: str) -> bytes:
    """PNG: success rate against palm offset (left, cm) and rotation (right, deg), one line per demo, Wilson 95%
    intervals as error bars, the 80% acceptance bar dashed."""
    from naf_bench.viz import figure_png_bytes, pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.8), dpi=110, sharey=True)
    scale = {"position": 100.0, "rotation": 1.0}
    labels = {"position": "palm offset (cm)", "rotation": "palm rotation (deg)"}
    spread = 0.08 * (len(sweeps) > 1)
    for ax, kind in zip(axes, KINDS):
        for j, sweep in enumerate(sweeps):
            levels = [lv for lv in sweep["levels"] if lv["kind"] == kind]
            x = np.array([lv["magnitude"] * scale[kind] for lv in levels])
            x = x * (1 + spread * (j - (len(sweeps) - 1) / 2) / max(len(sweeps), 1))  # side by side, not on top
            rate = np.array([lv["successes"] / lv["trials"] for lv in levels])
            lo = np.array([lv["wilson_95"][0] for lv in levels])
            hi = np.array([lv["wilson_95"][1] for lv in levels])
            ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], marker="o", ms=4, capsize=3, lw=1.2, label=sweep["demo"])
        ax.axhline(0.8, color="0.5", ls="--", lw=0.8, label="80% bar")
        ax.set_xlabel(labels[kind])
        ax.set_ylim(-0.03, 1.03)
        ax.set_xticks([lv * scale[kind] for lv in (POSITION_LEVELS_M if kind == "position" else ROTATION_LEVELS_DEG)])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("lift-test success rate")
    n = sorted({s["perturbations_per_level"] for s in sweeps})
    axes[0].set_title(f"palm moved ({'/'.join(map(str, n))} per level)", fontsize=9)
    axes[1].set_title("palm turned about a random axis", fontsize=9)
    axes[1].legend(fontsize=7, loc="lower left", ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return figure_png_bytes(fig)


def summary_markdown(sweeps: Sequence[dict]) -> str:
    """A Markdown table: each demo's successes at every sweep level, with Wilson 95% intervals."""
    levels = sweep_levels()
    head = ["demo"] + [f"{m * 100:g} cm" if k == "position" else f"{m:g} deg" for k, m in levels]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in sweeps:
        cells = {(lv["kind"], lv["magnitude"]): format_rate(lv["successes"], lv["trials"]) for lv in s["levels"]}
        lines.append("| " + " | ".join([s["demo"]] + [cells.get(lv, "") for lv in levels]) + " |")
    return "\n".join(lines) + "\n"


def demo_names(requested: str) -> list[str]:
    """The demos ``--demo`` names: one name or "all"; an unknown one lists the allowed names."""
    from naf_bench.eval.experiments import load_experiments

    names = [d.name for d in load_experiments().demos]
    if requested == "all":
        return names
    if requested not in names:
        raise NafBenchError(f"unknown demo {requested!r}; valid demos: all, {', '.join(names)}")
    return [requested]


def write_robustness(names: Sequence[str], cfg: BenchConfig, count: int, out: Path,
                     log: Callable[[str], None] = print) -> list[Path]:
    """Sweep each demo and write ``<demo>.json`` and ``<demo>.png`` in ``out``, then ``summary.png`` and
    ``summary.md`` over every demo swept there (this run's and earlier ones', in experiments-file order); the paths
    written. Every demo file is loaded before anything runs."""
    from naf_bench.eval.demos import load_demo
    from naf_bench.io import atomic_write_bytes, atomic_write_json, ensure_writable_dir

    if count < 1:
        raise NafBenchError(f"--perturbations must be at least 1, got {count}")
    for name in names:
        load_demo(name)  # a missing or malformed demo file is bad input
    out = ensure_writable_dir(out)
    written = []
    for name in names:
        sweep = demo_sweep(name, cfg, count, log)
        atomic_write_json(out / f"{name}.json", sweep)
        atomic_write_bytes(out / f"{name}.png", sweep_figure([sweep], f"demo {name}: lift-test success under palm perturbations"))
        written += [out / f"{name}.json", out / f"{name}.png"]
    every = [json.loads((out / f"{name}.json").read_text()) for name in demo_names("all") if (out / f"{name}.json").exists()]
    atomic_write_bytes(out / "summary.png", sweep_figure(every, "every demo: lift-test success under palm perturbations"))
    atomic_write_bytes(out / "summary.md", summary_markdown(every).encode())
    return written + [out / "summary.png", out / "summary.md"]
