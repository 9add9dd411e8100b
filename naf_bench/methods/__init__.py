"""Grasp-transfer methods, registered by name: each a composition of a feature field and the optimiser.

The backbone is chosen apart (``--backbone``), so every method runs on the
same per-point features. Built in:

- ``naf``: the Neural Attention Field (a transformer decoder pre-trained
  self-supervised on the row's pre-training scenes);
- ``sparsedff``: SparseDFF (per-view points, cross-view pruning, a refinement
  MLP trained on the pre-training scenes, IDW field);
- ``dff``: a distilled feature field (multi-view averaged features, IDW);
- controls that measure where NAF's gain comes from (not in the paper):
  ``naf_idw_residual`` (the first NAF decoder: IDW weights times a bounded
  learned factor) and ``dff_sharp`` (IDW with one learned power, no attention);
- ``oracle``: the ceiling of each row, from ground truth (:mod:`naf_bench.methods.oracle`):
  the only method that sets ``uses_ground_truth``, so the transfer stage hands it a
  :class:`GroundTruth`; every other method never sees one.

A new method is a :class:`Method` (or a subclass overriding any step)
registered under its own name, from any module::

    from naf_bench.methods import METHODS, Method
    METHODS.register(Method("mine", "my field", field="my_field_kind"))

then ``naf-bench run --plugin my_module --method mine``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from naf_bench.registry import Registry

if TYPE_CHECKING:
    from naf_bench.eval.demos import Demo
    from naf_bench.optim.transfer import OptimResult
    from naf_bench.scene.world import PlacedObject, Scene


@dataclass(frozen=True)
class GroundTruth:
    """What only a method with ``uses_ground_truth`` is given: the settled test scene and the demo with its own
    settled scene (object rest poses in the world frame, m)."""

    scene: Scene
    """The settled test scene the lift test starts from."""
    demo: Demo
    demo_scene: Scene
    """The settled scene the demo grasp was recorded in."""

    @property
    def target(self) -> PlacedObject:
        """The test scene's target at its rest pose."""
        return self.scene.objects[self.scene.object_index(self.scene.target) - 1]

    @property
    def demo_target(self) -> PlacedObject:
        """The demo's object at its rest pose in the demo scene."""
        return self.demo_scene.objects[self.demo_scene.object_index(self.demo.target) - 1]

    @property
    def same_object(self) -> bool:
        """Whether demo and test grasp the same object instance (same category and mesh)."""
        a, b = self.target.model, self.demo_target.model
        return a.category == b.category and a.vertices.shape == b.vertices.shape and bool(np.array_equal(a.vertices, b.vertices))


@dataclass(frozen=True)
class Method:
    """A grasp-transfer method: which field it builds and how it optimises the hand in it."""

    name: str
    description: str
    field: str
    """Name of a field kind in :data:`naf_bench.fields.registry.FIELDS`."""
    uses_ground_truth: bool = False
    """True only for a ceiling: the transfer stage then passes ``ground_truth=GroundTruth(...)`` to :meth:`transfer`."""
    selects_by_lift: bool = False
    """True only for a ceiling: the select stage lift-tests the reachable candidates, lowest energy first, in the test
    scene and executes the first that succeeds (the lowest-energy reachable one if none does)."""

    def field_kind(self):
        from naf_bench.fields.registry import FIELDS

        return FIELDS.get(self.field)

    def pretrain(self, scenes, cfg, device: str = "cpu"):
        """What the field learns from the pre-training scenes (cached on disk), or None."""
        return self.field_kind().load_or_pretrain(scenes, cfg.fields, seed=0, device=device)

    def build_field(self, scene, cfg, pretrained, device: str = "cpu"):
        """The field around one scene's features."""
        return self.field_kind().build(scene, cfg.fields, pretrained, device)

    def transfer(self, hand, field, target_features: torch.Tensor, scene_points: np.ndarray, cfg, generator: torch.Generator,
                 demo_grasp=None, demo_distances: torch.Tensor | None = None):
        """Optimise the hand in ``field`` towards the demo's features (paper Eq. 6-7). ``demo_grasp`` (a
        :class:`naf_bench.lift.protocol.Grasp`, in the demo scene's frame): the demo hand itself, whose palm tilt
        centres the tilt prior (``optim.tilt_centre``); ``demo_distances`` (1, Q): its query points' distances to the
        demo cloud (m), the free-space term's reference (``optim.w_free_space``)."""
        from naf_bench.optim.transfer import transfer_grasp

        rotation = None if demo_grasp is None else demo_grasp.rotation
        return transfer_grasp(hand, field, target_features, scene_points, cfg.optim, generator, demo_rotation=rotation,
                              demo_distances=demo_distances)

    def restart(self, hand, result: OptimResult, index: int) -> OptimResult:
        """``result`` with restart ``index`` as the one to execute (the select stage tries them lowest energy first)."""
        from naf_bench.optim.transfer import select_restart

        return select_restart(hand, result, index)


METHODS: Registry[Method] = Registry("method")


METHODS.register(Method("naf", "Neural Attention Field: attention decoder pre-trained self-supervised (the paper's method)", field="naf"))
METHODS.register(Method("sparsedff", "SparseDFF: pruned per-view features refined by a cross-view MLP, IDW field (baseline)", field="sparsedff"))
METHODS.register(Method("dff", "DFF: multi-view averaged features, inverse-distance-weighted field (baseline)", field="dff"))
METHODS.register(Method("naf_idw_residual", "Control: the first NAF decoder, IDW weights times a bounded learned factor over 512 key points "
                        "(measures the paper's decoder against it)", field="naf_idw_residual"))
METHODS.register(Method("dff_sharp", "Control: DFF with one learned IDW power p (NAF's objective), no attention "
                        "(is NAF's gain attention or sharpening?)", field="dff_sharp"))

from naf_bench.methods import oracle as _oracle  # noqa: E402,F401  (registers "oracle")
