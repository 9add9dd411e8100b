"""Pictures shared by every stage (matplotlib, off-screen Agg backend)."""

from __future__ import annotations

import io

import numpy as np


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def figure_png_bytes(fig) -> bytes:
    """PNG bytes of a matplotlib figure (no timestamps, so the bytes are reproducible)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi, metadata={"Software": None})
    _figure().close(fig)
    return buf.getvalue()


def cloud_preview(points: np.ndarray, colors: np.ndarray, title: str = "", max_points: int = 20000) -> bytes:
    """PNG of a point cloud from three viewpoints (two obliques and top-down), world frame."""
    plt = _figure()
    if len(points) > max_points:
        idx = np.linspace(0, len(points) - 1, max_points).astype(int)
        points, colors = points[idx], colors[idx]
    fig = plt.figure(figsize=(12, 4.2), dpi=100)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, radius = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 0.05)
    for k, (elev, azim, name) in enumerate([(30, -60, "oblique"), (30, 120, "opposite oblique"), (90, -90, "top (x right, y up)")]):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colors / 255.0, s=0.6, depthshade=False, linewidths=0)
        ax.set_xlim(centre[0] - radius, centre[0] + radius)
        ax.set_ylim(centre[1] - radius, centre[1] + radius)
        ax.set_zlim(max(centre[2] - radius, lo[2] - 0.01), centre[2] + radius)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title(name, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return figure_png_bytes(fig)
