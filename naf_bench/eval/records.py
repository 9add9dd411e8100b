"""Per-trial records: one JSON file a trial, written atomically, so a run resumes where it stopped.

Layout under a results folder::

    records/<row slug>/<method>/seed_<seed>.json

A record is made as a :class:`TrialRecord` and stored as its :meth:`TrialRecord.to_dict`;
:func:`config_hash` tells records of different settings or inputs apart. Tables are
rebuilt from these files alone (:mod:`naf_bench.eval.tables`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import re
import subprocess
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from naf_bench.config import BenchConfig
from naf_bench.errors import NafBenchError
from naf_bench.io import atomic_write_json, to_json

if TYPE_CHECKING:
    from naf_bench.eval.experiments import Row
    from naf_bench.lift.protocol import LiftResult

RECORD_VERSION = 1
"""Bumped whenever the record layout changes."""


def slug(name: str) -> str:
    """A file-system-safe form of a row name (``scene/monkey_back->horse`` -> ``scene__monkey_back-to-horse``)."""
    s = name.replace("->", "-to-").replace("/", "__")
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", s).strip("_")


def record_path(root: Path, row: str, method: str, seed: int) -> Path:
    return Path(root) / "records" / slug(row) / method / f"seed_{seed:03d}.json"


@lru_cache(maxsize=1)
def software_versions() -> dict[str, str]:
    """Versions of the pieces that decide a trial's outcome, and the git commit when available."""
    import mujoco
    import numpy
    import torch

    import naf_bench

    versions = {
        "naf_bench": naf_bench.__version__,
        "mujoco": mujoco.__version__,
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    try:
        here = Path(naf_bench.__file__).resolve().parents[1]
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5)
        if commit.returncode == 0:
            versions["git_commit"] = commit.stdout.strip()
            status = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "naf_bench"],
                                    capture_output=True, text=True, timeout=5)
            # the commit alone does not say what ran when the package's code had uncommitted edits
            versions["git_dirty"] = bool(status.stdout.strip()) if status.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return versions


def config_hash(cfg: BenchConfig, input_files: Iterable[Path] = (), row: Row | None = None) -> str:
    """Short SHA-256 of what decides a trial's result: the settings (less ``fields.cache_dir``, which only says
    where pre-training is cached), the content of ``input_files`` and, given a ``row``, its test task, demo and
    pre-training scenes. Records of different hashes never mix."""
    settings = dataclasses.asdict(cfg)
    settings["fields"].pop("cache_dir", None)
    digest = hashlib.sha256(to_json(settings, indent=None).encode())
    if row is not None:
        digest.update(f"\nrow {row.test} {row.demo} {' '.join(map(str, row.pretrain))}".encode())
    for path in input_files:
        path = Path(path)
        try:
            content = hashlib.sha256(path.read_bytes()).hexdigest()
        except OSError as exc:
            raise NafBenchError(f"cannot read {str(path)!r}, an input of the trials: {exc.strerror}") from None
        digest.update(f"\n{path.name} {content}".encode())
    return digest.hexdigest()[:16]


def row_input_files(row: Row) -> list[Path]:
    """The files a row's trials read: the task files (TOML) of its test, pre-training and demo scenes (tasks
    defined in code have none), the demo grasp (JSON), the object asset index (it holds every asset's SHA-256)
    and the robot arm's MJCF."""
    from naf_bench.eval.demos import demo_path, load_demo
    from naf_bench.objects.library import ASSET_DIR, INDEX_NAME
    from naf_bench.robot.model import UR10E_XML
    from naf_bench.scene.tasks import TASKS

    demo = load_demo(row.demo)
    tasks = [row.test, *(ref.task for ref in row.pretrain), demo.task]
    sources = dict.fromkeys(TASKS.get(t).source for t in tasks)
    return [Path(s) for s in sources if s] + [demo_path(row.demo), ASSET_DIR / INDEX_NAME, UR10E_XML]


def row_config_hash(cfg: BenchConfig, row: Row) -> str:
    """:func:`config_hash` of the trials of ``row``: settings, the row's scenes and demo, and its input files."""
    return config_hash(cfg, row_input_files(row), row)


@dataclass(frozen=True)
class GraspRecord:
    """The executed hand: palm position (3,) world frame (m), palm rotation (3, 3), 22 joints (rad, HAND_JOINTS)."""

    position: np.ndarray
    rotation: np.ndarray
    joints: np.ndarray


@dataclass(frozen=True)
class OptimisationRecord:
    """What the grasp optimisation did (energies are dimensionless sums of the paper's Eq. 6-7 terms)."""

    energy: float
    """Final energy of the executed restart."""
    terms: dict[str, float]
    """Its energy terms."""
    restart_energies: list[float]
    """Final energy of every restart."""
    best_restart: int
    """The executed restart."""
    lowest_energy_restart: int
    """The restart of lowest energy (differs from ``best_restart`` when the arm could not reach it)."""
    reachability_by_restart: list[dict] | None
    """Restarts checked for the arm's reach, lowest energy first; None if none was checked."""
    palm_trajectory: list[np.ndarray]
    """Palm positions (3,) world frame (m) of the executed restart during the optimisation."""
    feature_scale: float = 1.0
    """What the feature term was divided by (``optim.normalise_feature_term``; 1: not divided)."""
    field_evaluation: dict | None = None
    """How the optimiser read the field: ``path`` "baked" (``fields.bake``, with nodes baked and query points
    answered per level; the seconds baking took are ``timings_s["optimise_detail"]["bake"]``) or "exact"."""
    steps_run: int | None = None
    """Adam steps taken (fewer than ``optim.steps`` when the early stop ended the run)."""


@dataclass(frozen=True)
class AblationSetting:
    """The pre-training of an ablation record (paper Fig. 6): how many scenes, and whether the demo's was one."""

    scenes: int
    with_demo_scene: bool


@dataclass(frozen=True)
class TrialRecord:
    """One trial: what ran (row, method, seed, settings, versions), the grasp, and, if lifted, what the lift test
    measured. :meth:`to_dict` is the stored JSON form."""

    row: str
    table: str
    method: str
    seed: int
    test_task: str
    demo: str
    target: str | None
    target_parts: tuple[str, ...]
    pretrain: tuple[str, ...]
    """The row's pre-training scenes, ``task:seed``."""
    backbone: str
    grasp: GraspRecord
    optimisation: OptimisationRecord
    query_to_target_part_m: float | None
    """Mean distance (m) from the hand's query points to the demo's target part in the test cloud."""
    scene_points: int
    """Points of the test scene's cloud."""
    versions: dict
    config_hash: str
    config: BenchConfig
    torch_threads: int
    timings_s: dict
    """Wall time (s) by stage: sense, features, field, optimise, select, lift (and lift_detail; optimise_detail's
    bake, the part of optimise spent baking the field, when it was baked)."""
    lift: LiftResult | None = None
    """None for a lift-free record (the ablation)."""
    ablation: AblationSetting | None = None
    field_minimum: dict | None = None
    """The field-minimum diagnostic (:mod:`naf_bench.eval.field_minimum`), when ``optim.field_minimum`` is on."""

    def to_dict(self) -> dict:
        """The JSON form (numpy arrays are written as lists by :func:`write_record`)."""
        opt = self.optimisation
        out = {
            "row": self.row, "table": self.table, "method": self.method, "seed": int(self.seed),
            "test_task": self.test_task, "demo": self.demo, "target": self.target,
            "target_parts": list(self.target_parts), "pretrain": list(self.pretrain), "backbone": self.backbone,
            "grasp": {"position": self.grasp.position, "rotation": self.grasp.rotation, "joints": self.grasp.joints},
            "optimisation": {"energy": opt.energy, "terms": opt.terms, "restart_energies": opt.restart_energies,
                             "best_restart": opt.best_restart, "lowest_energy_restart": opt.lowest_energy_restart,
                             "reachability_by_restart": opt.reachability_by_restart,
                             "palm_trajectory": opt.palm_trajectory, "feature_scale": opt.feature_scale,
                             "field_evaluation": opt.field_evaluation, "steps_run": opt.steps_run},
            "query_to_target_part_m": self.query_to_target_part_m, "scene_points": int(self.scene_points),
            "versions": self.versions, "config_hash": self.config_hash, "config": dataclasses.asdict(self.config),
            "torch_threads": int(self.torch_threads), "timings_s": self.timings_s,
        }
        if self.ablation is not None:
            out["ablation"] = dataclasses.asdict(self.ablation)
        if self.field_minimum is not None:
            out["field_minimum"] = self.field_minimum
        if self.lift is not None:
            r = self.lift
            out.update({"outcome": r.outcome, "success": r.success, "lift_success": r.lift_success,
                        "semantic_success": r.semantic_success, "reason": r.reason, "measures": r.measures})
        return out


def write_record(path: Path, record: TrialRecord | dict) -> None:
    """Write a trial record atomically (a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    data = record.to_dict() if isinstance(record, TrialRecord) else record
    atomic_write_json(path, {"record_version": RECORD_VERSION, **data})


def read_record(path: Path) -> dict:
    """Read one record; a damaged file is an error naming it."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise NafBenchError(f"cannot read trial record {str(path)!r}: {exc}") from None
    if record.get("record_version") != RECORD_VERSION:
        raise NafBenchError(f"trial record {str(path)!r} has version {record.get('record_version')}, expected {RECORD_VERSION}")
    return record


def check_same_settings(paths: Iterable[Path], want_hash: str) -> None:
    """Refuse records made with other settings or inputs than ``want_hash`` (a :func:`config_hash`): the error
    names the first such record and both hashes; nothing is replaced."""
    for path in paths:
        got = read_record(path).get("config_hash")
        if got != want_hash:
            raise NafBenchError(f"record {path} was made with other settings or input files (config {got}, now "
                                f"{want_hash}): resume with the same --set options and files, or use another --out "
                                "(nothing was overwritten)")


def load_records(root: Path) -> list[dict]:
    """Every trial record under ``root/records``, sorted by path."""
    base = Path(root) / "records"
    if not base.is_dir():
        return []
    return [read_record(p) for p in sorted(base.rglob("seed_*.json"))]
