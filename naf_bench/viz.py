"""Plotting helpers shared by every picture (matplotlib, off-screen Agg backend)."""

from __future__ import annotations

import io

import numpy as np


def pyplot():
    """``matplotlib.pyplot`` on the off-screen Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def figure_png_bytes(fig) -> bytes:
    """PNG bytes of a matplotlib figure (no timestamps, so the bytes are reproducible); closes the figure."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, metadata={"Software": None})
    pyplot().close(fig)
    return buf.getvalue()


def set_cube_limits(ax, points: np.ndarray, floor_z: float | None = None, min_half_side_m: float = 0.05) -> None:
    """Equal-scaled 3D axes: a cube around ``points`` (m), its bottom not below ``floor_z`` when given."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, min_half_side_m)
    bottom = centre[2] - half if floor_z is None else max(centre[2] - half, floor_z)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(bottom, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
