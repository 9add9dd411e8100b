"""What the benchmark scripts share: their command line, stacked bar charts and writing their figure.

The scripts run as ``python benchmarks/bench_NAME.py``, so this folder is on the import path; each imports
this module before naf_bench, so MUJOCO_GL is set before MuJoCo loads.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # before naf_bench loads MuJoCo

from naf_bench.paths import PROJECT_ROOT
from naf_bench.viz import figure_png_bytes, pyplot

__all__ = ["benchmark_parser", "pyplot", "stacked_barh", "write_figure"]


def benchmark_parser(doc: str, name: str, repeats: int | None = None) -> argparse.ArgumentParser:
    """A parser described by the script's docstring; ``--out`` defaults to results/figures/<name>.png, ``--repeats`` to ``repeats``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    if repeats is not None:
        parser.add_argument("--repeats", type=int, default=repeats)
    parser.add_argument("--out", default=str(PROJECT_ROOT / "results" / "figures" / f"{name}.png"))
    return parser


def stacked_barh(ax, rows, segments: dict[str, list[float]], colours=None) -> np.ndarray:
    """One horizontal bar a row, made of one segment a key of ``segments`` (its width in each row), left to right;
    returns where the bars end."""
    left = np.zeros(len(rows))
    for k, (label, widths) in enumerate(segments.items()):
        widths = np.asarray(widths, dtype=float)
        ax.barh(rows, widths, left=left, label=label, **({} if colours is None else {"color": colours[k]}))
        left += widths
    return left


def write_figure(fig, out: str | Path) -> None:
    """Write ``fig`` as PNG to ``out`` (its folder made if missing) and say where."""
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(figure_png_bytes(fig))
    print(f"figure: {path}")
