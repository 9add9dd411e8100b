"""2D feature backbones, registered by name, and the patch-feature maps they return.

A backbone turns the four RGBD views of a scene into one :class:`FeatureMap`
per view: a coarse grid of patch features (as a ViT/14 produces) that is read
at any pixel by bilinear upsampling. Upsampling lazily, only at the pixels
that are needed, gives exactly what upsampling the whole grid to image size
would (``torch.nn.functional.interpolate``, bilinear, ``align_corners=False``)
without holding H x W x C floats per view.

Add a backbone with ``@BACKBONES.register`` on a :class:`Backbone` subclass
that sets the class attributes ``name`` and ``description`` (shown by
``naf-bench list``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from naf_bench.features.config import FeatureConfig
from naf_bench.registry import Registry
from naf_bench.sensing.cameras import RGBDView


@dataclass(frozen=True)
class FeatureMap:
    """Patch features of one view, stretched over the whole image.

    ``grid`` (h, w, C) float32 covers the image of ``image_shape`` (H, W)
    pixels uniformly: cell (i, j) is centred at pixel row ``(i + 0.5) * H / h
    - 0.5`` and column ``(j + 0.5) * W / w - 0.5``.
    """

    grid: np.ndarray
    image_shape: tuple[int, int]

    @property
    def dim(self) -> int:
        return int(self.grid.shape[2])

    def sample(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Bilinearly upsampled features (N, C) at pixel positions (row, column), sub-pixel allowed."""
        h, w, _ = self.grid.shape
        H, W = self.image_shape
        y0, y1, wy = _source_index(np.asarray(rows, np.float64), h, H)
        x0, x1, wx = _source_index(np.asarray(cols, np.float64), w, W)
        g = self.grid
        top = g[y0, x0] * (1 - wx)[:, None] + g[y0, x1] * wx[:, None]
        bottom = g[y1, x0] * (1 - wx)[:, None] + g[y1, x1] * wx[:, None]
        return (top * (1 - wy)[:, None] + bottom * wy[:, None]).astype(np.float32)

    def dense(self) -> np.ndarray:
        """The whole upsampled image (H, W, C); large, for pictures and tests."""
        H, W = self.image_shape
        rows, cols = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
        return self.sample(rows.ravel(), cols.ravel()).reshape(H, W, self.dim)


def _source_index(dst: np.ndarray, n_src: int, n_dst: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Neighbouring source cells and weight of a destination pixel, as PyTorch's bilinear (align_corners=False)."""
    src = np.maximum((dst + 0.5) * (n_src / n_dst) - 0.5, 0.0)
    i0 = np.minimum(np.floor(src).astype(np.int64), n_src - 1)
    i1 = np.minimum(i0 + 1, n_src - 1)
    return i0, i1, src - i0


class Backbone:
    """Per-view patch features of a scene's RGBD views."""

    name: str = ""
    """The name it is registered under in :data:`BACKBONES` (``--backbone``)."""
    description: str = ""
    """One line for `naf-bench list`."""

    def __init__(self, cfg: FeatureConfig, device: str = "cpu"):
        self.cfg = cfg
        self.device = device

    @property
    def dim(self) -> int:
        """Feature channels C."""
        raise NotImplementedError

    def extract(self, views: list[RGBDView], rng: np.random.Generator) -> list[FeatureMap]:
        """One :class:`FeatureMap` per view; ``rng`` drives any randomness (the synthetic backbone's noise)."""
        raise NotImplementedError


BACKBONES: Registry[type[Backbone]] = Registry("backbone")


def make_backbone(cfg: FeatureConfig, device: str = "cpu", name: str | None = None) -> Backbone:
    """The backbone ``name`` (default ``cfg.backbone``), ready to run; missing weights raise NafBenchError."""
    return BACKBONES.get(name or cfg.backbone)(cfg, device)


# The built-in backbones register themselves on import.
from naf_bench.features import dinov2 as _dinov2  # noqa: E402,F401
from naf_bench.features import synthetic as _synthetic  # noqa: E402,F401
