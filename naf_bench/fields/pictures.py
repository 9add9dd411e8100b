"""Pictures of feature fields: the cloud coloured by the PCA of its features (raw and through the field)."""

from __future__ import annotations

import numpy as np
import torch

from naf_bench.fields.base import FeatureField


class FeaturePCA:
    """Three principal components of a feature set, mapped to RGB in [0, 1] by robust per-component ranges."""

    def __init__(self, features: np.ndarray):
        f = np.asarray(features, dtype=np.float64)
        self.mean = f.mean(axis=0)
        _, _, vt = np.linalg.svd(f - self.mean, full_matrices=False)
        self.components = vt[:3]
        proj = (f - self.mean) @ self.components.T
        self.lo, self.hi = np.percentile(proj, 2, axis=0), np.percentile(proj, 98, axis=0)

    def colours(self, features: np.ndarray) -> np.ndarray:
        """(N, 3) uint8 colours of features (N, C) in this PCA basis."""
        proj = (np.asarray(features, dtype=np.float64) - self.mean) @ self.components.T
        rgb = (proj - self.lo) / np.maximum(self.hi - self.lo, 1e-12)
        if rgb.shape[1] < 3:  # fewer than three channels: pad with grey
            rgb = np.concatenate([rgb, np.full((len(rgb), 3 - rgb.shape[1]), 0.5)], axis=1)
        return (np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)


def field_at_points(field: FeatureField, points: np.ndarray, batch: int = 4096) -> np.ndarray:
    """(N, C) field features at points (N, 3), without gradients."""
    out = []
    with torch.no_grad():
        for s in range(0, len(points), batch):
            q = torch.as_tensor(points[s:s + batch], dtype=torch.float32, device=field.device)[None]
            out.append(field(q)[0].cpu().numpy())
    return np.concatenate(out)


def pca_figure(points: np.ndarray, raw: np.ndarray, through_field: np.ndarray, title: str) -> bytes:
    """PNG: the cloud coloured by the PCA of its raw point features (top) and of the field at the points (bottom).

    One PCA basis (fitted on the raw features) colours both rows, so equal
    colours mean equal features.
    """
    from naf_bench.viz import figure_png_bytes, pyplot, set_cube_limits

    plt = pyplot()
    pca = FeaturePCA(raw)
    rows = [("raw point features", pca.colours(raw)), ("field at the points", pca.colours(through_field))]
    fig = plt.figure(figsize=(10, 9), dpi=100)
    for r, (name, colours) in enumerate(rows):
        for c, (elev, azim, view) in enumerate([(30, -60, "oblique"), (90, -90, "top (x right, y up)")]):
            ax = fig.add_subplot(2, 2, 2 * r + c + 1, projection="3d")
            ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colours / 255.0, s=1.0, depthshade=False, linewidths=0)
            set_cube_limits(ax, points)
            ax.view_init(elev=elev, azim=azim)
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            if elev == 90:
                ax.set_zticks([])
            else:
                ax.set_zlabel("z (m)")
            ax.set_title(f"{name}, {view}", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    return figure_png_bytes(fig)
