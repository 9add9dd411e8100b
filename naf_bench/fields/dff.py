"""DFF (the distilled-feature-field baseline): multi-view averaged point features, interpolated by Eq. 2."""

from __future__ import annotations

from naf_bench.features.backproject import SceneFeatures
from naf_bench.fields.base import FeatureField, FieldKind, Pretrained
from naf_bench.fields.config import FieldsConfig
from naf_bench.fields.idw import IDWField, thinned
from naf_bench.fields.registry import FIELDS


@FIELDS.register
class DFFKind(FieldKind):
    name = "dff"
    description = "DFF: each point's feature averaged over the views that see it, inverse-distance weighted (Eq. 2)."

    def build(self, scene: SceneFeatures, cfg: FieldsConfig, pretrained: Pretrained | None = None,
              device: str = "cpu") -> FeatureField:
        keep = thinned(scene.points, cfg.idw)
        return IDWField(scene.points[keep], scene.fused_features[keep], cfg.idw, device)
