"""Pictures of a sensed point cloud."""

from __future__ import annotations

import numpy as np

from naf_bench.viz import figure_png_bytes, pyplot, set_cube_limits


def cloud_preview(points: np.ndarray, colors: np.ndarray, title: str = "", max_points: int = 20000) -> bytes:
    """PNG of a point cloud from three viewpoints (two obliques and top-down), world frame."""
    plt = pyplot()
    if len(points) > max_points:
        idx = np.linspace(0, len(points) - 1, max_points).astype(int)
        points, colors = points[idx], colors[idx]
    fig = plt.figure(figsize=(12, 4.2), dpi=100)
    for k, (elev, azim, name) in enumerate([(30, -60, "oblique"), (30, 120, "opposite oblique"), (90, -90, "top (x right, y up)")]):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colors / 255.0, s=0.6, depthshade=False, linewidths=0)
        set_cube_limits(ax, points, floor_z=points[:, 2].min() - 0.01)
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title(name, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return figure_png_bytes(fig)
