"""Where the project's data lives: one definition of each folder (the package is installed editable from the repository)."""

from __future__ import annotations

from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[1]
"""The repository root (the folder above the package)."""
TASKS_DIR = PROJECT_ROOT / "tasks"
"""Task files (``*.toml``, one task each; tasks/README.md documents the format)."""
DEMOS_DIR = TASKS_DIR / "demos"
"""The synthesised one-shot demos (``<name>.json`` and a picture each)."""
EXPERIMENTS_FILE = PROJECT_ROOT / "experiments" / "paper.toml"
"""The paper's table rows, demos and ablation."""
ASSETS_DIR = PROJECT_ROOT / "assets"
"""Generated objects (``objects/``) and the robot MJCF (``shadow_ur10e/``)."""
