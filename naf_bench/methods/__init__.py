"""Grasp-transfer methods, registered by name: each a composition of a feature field and the optimiser.

The backbone is chosen apart (``--backbone``), so every method runs on the
same per-point features. Built in:

- ``naf``: the Neural Attention Field (a transformer decoder pre-trained
  self-supervised on the row's pre-training scenes);
- ``sparsedff``: SparseDFF (per-view points, cross-view pruning, a refinement
  MLP trained on the pre-training scenes, IDW field);
- ``dff``: a distilled feature field (multi-view averaged features, IDW).

A new method is a :class:`Method` (or a subclass overriding any step)
registered under its own name, from any module::

    from naf_bench.methods import METHODS, Method
    METHODS.register(Method("mine", "my field", field="my_field_kind"))

then ``naf-bench run --plugin my_module --method mine``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from naf_bench.registry import Registry


@dataclass(frozen=True)
class Method:
    """A grasp-transfer method: which field it builds and how it optimises the hand in it."""

    name: str
    description: str
    field: str
    """Name of a field kind in :data:`naf_bench.fields.registry.FIELDS`."""

    def field_kind(self):
        from naf_bench.fields.registry import FIELDS

        return FIELDS.get(self.field)

    def pretrain(self, scenes, cfg, device: str = "cpu"):
        """What the field learns from the pre-training scenes (cached on disk), or None."""
        return self.field_kind().load_or_pretrain(scenes, cfg.fields, seed=0, device=device)

    def build_field(self, scene, cfg, pretrained, device: str = "cpu"):
        """The field around one scene's features."""
        return self.field_kind().build(scene, cfg.fields, pretrained, device)

    def transfer(self, hand, field, target_features: torch.Tensor, scene_points: np.ndarray, cfg, generator: torch.Generator):
        """Optimise the hand in ``field`` towards the demo's features (paper Eq. 6-7)."""
        from naf_bench.optim.transfer import transfer_grasp

        return transfer_grasp(hand, field, target_features, scene_points, cfg.optim, generator)


METHODS: Registry[Method] = Registry("method")


METHODS.register(Method("naf", "Neural Attention Field: attention decoder pre-trained self-supervised (the paper's method)", field="naf"))
METHODS.register(Method("sparsedff", "SparseDFF: pruned per-view features refined by a cross-view MLP, IDW field (baseline)", field="sparsedff"))
METHODS.register(Method("dff", "DFF: multi-view averaged features, inverse-distance-weighted field (baseline)", field="dff"))
