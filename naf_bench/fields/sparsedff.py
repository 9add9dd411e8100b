"""SparseDFF (baseline): per-view points pruned by cross-view votes, features refined by a trained MLP, Eq. 2.

The refinement MLP is pre-trained on the pre-training scenes' per-view
points (cross-view InfoNCE, :mod:`naf_bench.features.sparsedff`) and cached
like NAF's decoder; :meth:`SparseDFFKind.build` then prunes the scene,
refines every kept point's own-view feature and interpolates them.
"""

from __future__ import annotations

import numpy as np
import torch

from naf_bench.errors import NafBenchError
from naf_bench.features.backproject import SceneFeatures
from naf_bench.features.config import SparseDFFConfig
from naf_bench.features.sparsedff import FeatureRefiner, prune_by_votes, refine, train_refiner
from naf_bench.fields.base import FeatureField, FieldKind, Pretrained
from naf_bench.fields.config import FieldsConfig
from naf_bench.fields.idw import IDWField, thinned
from naf_bench.fields.registry import FIELDS


@FIELDS.register
class SparseDFFKind(FieldKind):
    name = "sparsedff"
    description = "SparseDFF: per-view points pruned by cross-view votes, features refined by an MLP trained with cross-view InfoNCE, Eq. 2."
    needs_pretraining = True

    def training_arrays(self, scene: SceneFeatures) -> list[np.ndarray]:
        return [scene.points, scene.view_features, scene.view_ids]

    def hashed_config(self, cfg: FieldsConfig) -> object:
        import dataclasses

        return {"sparsedff": dataclasses.asdict(cfg.sparsedff)}

    def model_from(self, constructor: dict) -> torch.nn.Module:
        return FeatureRefiner(generator=torch.Generator().manual_seed(0), **constructor)

    def pretrain(self, scenes: list[SceneFeatures], cfg: FieldsConfig, generator: torch.Generator,
                 device: str = "cpu") -> Pretrained:
        data = []
        for s in scenes:
            keep = prune_by_votes(s.points, s.view_ids, cfg.sparsedff)
            data.append((s.points[keep], s.view_features[keep], s.view_ids[keep]))
        try:
            refiner, log = train_refiner(data, cfg.sparsedff, generator, device)
        except ValueError as exc:
            raise NafBenchError(f"sparsedff pre-training: {exc}") from None
        return Pretrained(self.name, refiner, log)

    def build(self, scene: SceneFeatures, cfg: FieldsConfig, pretrained: Pretrained | None = None,
              device: str = "cpu") -> FeatureField:
        if pretrained is None or not isinstance(pretrained.model, FeatureRefiner):
            raise NafBenchError("the sparsedff field needs its trained refiner: pass FIELDS.get('sparsedff').load_or_pretrain(...)")
        if pretrained.model.dim != scene.dim:
            raise NafBenchError(f"sparsedff refiner was trained on {pretrained.model.dim}-channel features, the scene has {scene.dim}")
        points, features = prune_and_refine(scene, cfg.sparsedff, pretrained.model, device)
        keep = thinned(points, cfg.idw)
        return IDWField(points[keep], features[keep], cfg.idw, device)


def prune_and_refine(scene: SceneFeatures, cfg: SparseDFFConfig, refiner: FeatureRefiner,
                     device: str = "cpu") -> tuple[np.ndarray, np.ndarray]:
    """The scene's points kept by cross-view voting and their refined own-view features."""
    keep = prune_by_votes(scene.points, scene.view_ids, cfg)
    return scene.points[keep], refine(refiner, scene.view_features[keep], device)
