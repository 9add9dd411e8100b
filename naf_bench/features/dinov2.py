"""The ``dinov2`` backbone: DINOv2 ViT-S/14 or ViT-B/14 through transformers' ``Dinov2Model``.

Each view's RGB is normalised with the ImageNet statistics, resized so both
sides are multiples of the patch size (the shorter near
``image_short_side_px``), and run through the network; the last layer's patch
tokens (after its final layer norm, class token dropped) form the patch grid,
which :class:`~naf_bench.features.backbones.FeatureMap` upsamples bilinearly
back to image size.

Weights are never downloaded: they come from ``local_path`` (a folder written
by ``save_pretrained``) or from the Hugging Face cache, always with
``local_files_only=True``. Missing weights raise :class:`NafBenchError` with
instructions.
"""

from __future__ import annotations

import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.features.backbones import BACKBONES, Backbone, FeatureMap
from naf_bench.features.config import FeatureConfig
from naf_bench.sensing.cameras import RGBDView

MODEL_IDS = {"vits14": "facebook/dinov2-small", "vitb14": "facebook/dinov2-base"}
"""Hugging Face model ids of the supported variants."""
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406])
IMAGENET_STD = np.array([0.229, 0.224, 0.225])


def _missing_weights_message(variant: str, where: str, reason: str) -> str:
    model_id = MODEL_IDS[variant]
    folder = f"weights/dinov2-{variant}"
    return (
        f"DINOv2 weights for {variant} ({model_id}) not found in {where} ({reason}). naf-bench never downloads. "
        f"On a machine with internet run: python -c \"from transformers import Dinov2Model; "
        f"Dinov2Model.from_pretrained('{model_id}').save_pretrained('{folder}')\", copy the folder {folder} here "
        f"and pass --set features.dinov2.local_path={folder} (or copy that machine's Hugging Face cache folder "
        f"hub/models--{model_id.replace('/', '--')} into this machine's cache, $HF_HOME or ~/.cache/huggingface). "
        f"The offline default backbone is `synthetic`."
    )


def load_dinov2(variant: str, local_path: str = "", device: str = "cpu"):
    """The ``Dinov2Model`` of ``variant`` from ``local_path`` or the local cache, in eval mode on ``device``."""
    if variant not in MODEL_IDS:
        raise NafBenchError(f"unknown DINOv2 variant {variant!r}; valid: {', '.join(MODEL_IDS)}")
    from pathlib import Path

    from transformers import Dinov2Model

    if local_path and not (Path(local_path) / "config.json").is_file():
        raise NafBenchError(_missing_weights_message(variant, f"folder {local_path!r}", "no config.json there"))
    source = local_path or MODEL_IDS[variant]
    where = f"folder {local_path!r}" if local_path else "the Hugging Face cache"
    try:
        model = Dinov2Model.from_pretrained(source, local_files_only=True)
    except (OSError, ValueError) as exc:
        reason = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
        raise NafBenchError(_missing_weights_message(variant, where, reason)) from None
    return model.to(device).eval()


def resized_shape(height: int, width: int, short_side: int, patch: int) -> tuple[int, int]:
    """Image size (H', W') with both sides multiples of ``patch``, the shorter near ``short_side`` (pixels)."""
    scale = short_side / min(height, width)
    return (max(patch, int(round(height * scale / patch)) * patch), max(patch, int(round(width * scale / patch)) * patch))


@BACKBONES.register
class Dinov2Backbone(Backbone):
    name = "dinov2"
    description = "DINOv2 ViT-S/14 or ViT-B/14 (transformers), last-layer patch tokens; local weights only, never downloaded."

    def __init__(self, cfg: FeatureConfig, device: str = "cpu"):
        super().__init__(cfg, device)
        self.dcfg = cfg.dinov2
        if self.dcfg.image_short_side_px < 14:
            raise NafBenchError(f"features.dinov2.image_short_side_px must be at least 14, got {self.dcfg.image_short_side_px}")
        self.model = load_dinov2(self.dcfg.variant, self.dcfg.local_path, device)
        self.patch = int(self.model.config.patch_size)

    @property
    def dim(self) -> int:
        return int(self.model.config.hidden_size)

    def extract(self, views: list[RGBDView], rng: np.random.Generator) -> list[FeatureMap]:
        """Patch features of each view; deterministic (``rng`` is unused)."""
        import torch
        import torch.nn.functional as F

        maps: list[FeatureMap] = []
        batch = max(1, self.dcfg.batch_views)
        for start in range(0, len(views), batch):
            chunk = views[start:start + batch]
            H, W = chunk[0].rgb.shape[:2]
            if any(v.rgb.shape[:2] != (H, W) for v in chunk):
                raise NafBenchError("dinov2: views of one batch must share their image size (set features.dinov2.batch_views=1)")
            h_px, w_px = resized_shape(H, W, self.dcfg.image_short_side_px, self.patch)
            rgb = np.stack([v.rgb for v in chunk]).astype(np.float32) / 255.0
            rgb = (rgb - IMAGENET_MEAN) / IMAGENET_STD
            pixels = torch.from_numpy(rgb.astype(np.float32)).permute(0, 3, 1, 2).to(self.device)
            pixels = F.interpolate(pixels, size=(h_px, w_px), mode="bilinear", align_corners=False, antialias=True)
            with torch.no_grad():
                tokens = self.model(pixel_values=pixels).last_hidden_state
            h, w = h_px // self.patch, w_px // self.patch
            grid = tokens[:, 1:1 + h * w].reshape(len(chunk), h, w, -1).float().cpu().numpy()
            maps += [FeatureMap(g, (H, W)) for g in grid]
        return maps
