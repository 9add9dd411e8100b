"""Where the project's data lives: one definition of each folder.

The data (task files, demos, the paper's experiments, generated assets) is found,
in order, in $NAF_BENCH_DATA_DIR (a folder holding ``tasks/``, ``experiments/`` and
``assets/``, e.g. a checkout of the repository); in the repository this package was
installed from (an editable install, or running from a checkout); and in the copy a
wheel installs under ``<prefix>/share/naf-bench``. The choice is made once, at import.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DATA_DIR_VARIABLE = "NAF_BENCH_DATA_DIR"
"""Environment variable naming a data folder that overrides the checkout and the installed copy."""


def _is_data_root(folder: Path) -> bool:
    return (folder / "tasks").is_dir() and (folder / "experiments").is_dir()


def find_data_root() -> Path:
    """The folder holding ``tasks/``, ``experiments/`` and ``assets/`` (see the module docstring for the order).

    Falls back to the checkout location even when it lacks the data, so that a
    missing task folder is reported by the code that needs it, with its path.
    """
    checkout = Path(__file__).resolve().parents[1]
    own = os.environ.get(DATA_DIR_VARIABLE)
    candidates = [Path(own).expanduser()] if own else []
    candidates += [checkout, Path(sys.prefix) / "share" / "naf-bench"]
    for folder in candidates:
        if _is_data_root(folder):
            return folder
    return checkout


PROJECT_ROOT = find_data_root()
"""The data root: the repository root in a checkout (see :func:`find_data_root`)."""
TASKS_DIR = PROJECT_ROOT / "tasks"
"""Task files (``*.toml``, one task each; tasks/README.md documents the format)."""
DEMOS_DIR = TASKS_DIR / "demos"
"""The synthesised one-shot demos (``<name>.json`` and a picture each)."""
EXPERIMENTS_FILE = PROJECT_ROOT / "experiments" / "paper.toml"
"""The paper's table rows, demos and ablation."""
ASSETS_DIR = PROJECT_ROOT / "assets"
"""Generated objects (``objects/``) and the robot MJCF (``shadow_ur10e/``)."""


def cache_folder(cache_dir: str | None) -> Path | None:
    """The per-user cache folder (pre-trained fields, sensed scenes) for the setting ``fields.cache_dir``; None
    when caching is off ("").

    An explicit folder wins; None looks up, in order, $NAF_BENCH_CACHE_DIR,
    $XDG_CACHE_HOME/naf-bench (an absolute $XDG_CACHE_HOME only, as the XDG
    spec asks) and ~/.cache/naf-bench. Unset and empty variables are skipped.
    """
    if cache_dir is not None:
        return Path(cache_dir).expanduser() if cache_dir else None
    own = os.environ.get("NAF_BENCH_CACHE_DIR")
    if own:
        return Path(own).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and Path(xdg).is_absolute():
        return Path(xdg) / "naf-bench"
    return Path.home() / ".cache" / "naf-bench"
