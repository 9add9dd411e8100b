"""Per-trial records: one JSON file a trial, written atomically, so a run resumes where it stopped.

Layout under a results folder::

    records/<row slug>/<method>/seed_<seed>.json

Tables are rebuilt from these files alone (:mod:`naf_bench.eval.tables`).
"""

from __future__ import annotations

import json
import platform
import re
import subprocess
from functools import lru_cache
from pathlib import Path

from naf_bench.errors import NafBenchError
from naf_bench.io import atomic_write_json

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


def write_record(path: Path, record: dict) -> None:
    """Write a trial record atomically (a temporary file, then a rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, {"record_version": RECORD_VERSION, **record})


def read_record(path: Path) -> dict:
    """Read one record; a damaged file is an error naming it."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise NafBenchError(f"cannot read trial record {str(path)!r}: {exc}") from None
    if record.get("record_version") != RECORD_VERSION:
        raise NafBenchError(f"trial record {str(path)!r} has version {record.get('record_version')}, expected {RECORD_VERSION}")
    return record


def load_records(root: Path) -> list[dict]:
    """Every trial record under ``root/records``, sorted by path."""
    base = Path(root) / "records"
    if not base.is_dir():
        return []
    return [read_record(p) for p in sorted(base.rglob("seed_*.json"))]
