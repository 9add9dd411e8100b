"""Settings of the feature stage: backbones, back-projection and SparseDFF's pruning and refinement."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class SyntheticBackboneConfig:
    """The ``synthetic`` backbone: a stand-in for a 2D foundation model with DINOv2's flaws (docs/features.md)."""

    dim: int = 48
    """Feature channels C."""
    patch_px: int = 14
    """Side of the square patches the codes are pooled over, as a ViT/14 sees the image (pixels)."""
    quality: float = 0.7
    """Per-patch white noise in [0, 1]: 1 none; its standard deviation is 0.6 * (1 - quality) (unit code = 1)."""
    part_weight: float = 1.0
    """Weight of the part-role code (one code per role; the flaws below perturb it)."""
    position_weight: float = 0.8
    """Weight of the code of the pixel's position within its part (normalised part-frame coordinates)."""
    angle_weight: float = 0.5
    """Weight of the code of the pixel's angle about its part's axis, from the object's dorsal side (unsigned, so
    mirror parts share it; 0: none, the in-part position code then sees only along and across the axis, as before
    2026-12-24). 0.5 leaves the calibration within DINOv2's (docs/features.md: PCK@0.1 53.0 against 53.7 without)."""
    object_weight: float = 0.3
    """Weight of the object-appearance code (from the object's mean colour)."""
    code_seed: int = 20240
    """Seed of the fixed random codes: the stand-in model's 'weights', shared by every scene."""
    symmetric_confusion: float = 0.9
    """Flaw: cosine similarity of paired parts' codes (left/right arm) in [0, 1]; 0 independent codes (cosine)."""
    drift: float = 0.3
    """Flaw: 1 - cosine similarity of one role's code on two objects of unrelated paint, in [0, 1]; 0 none (cosine)."""
    drift_colour_scale: float = 0.1
    """Colour distance over which the drift decorrelates: kernel length scale (mean-RGB units, channels in [0, 1])."""
    view_noise: float = 0.08
    """Flaw: RMS vector norm of the per-view, spatially correlated noise field (unit code = 1); 0 none."""
    view_noise_scale_patches: float = 4.0
    """Correlation length of that noise field (patches)."""
    view_shift: float = 0.3
    """Flaw: weight of the view-dependent shift, a code of the direction from the point to the camera (unit code = 1); 0 none."""
    distractor_aliasing: float = 0.6
    """Flaw: cosine similarity of a part-less object's code to the part it resembles (can: leg/handle, ball: head); 0 none (cosine)."""
    boundary_bleed: float = 1.0
    """Flaw: 0 per-pixel codes; 1 ViT/14 patch pooling (fg/bg mix at silhouettes); up to 2 adds a 3x3-patch blur (dimensionless)."""

    @classmethod
    def without_flaws(cls, **overrides) -> "SyntheticBackboneConfig":
        """Every flaw and all noise off: per-pixel codes that do not depend on the viewing direction (sanity checks)."""
        return cls(**{**FLAWS_OFF, **overrides})

    def flawless(self) -> "SyntheticBackboneConfig":
        """These settings with every flaw and all noise off (the codes' dimension, weights and seed kept)."""
        return dataclasses.replace(self, **FLAWS_OFF)


FLAWS_OFF = dict(quality=1.0, symmetric_confusion=0.0, drift=0.0, view_noise=0.0, view_shift=0.0,
                 distractor_aliasing=0.0, boundary_bleed=0.0)
"""The flaw settings of :class:`SyntheticBackboneConfig` that turn every flaw and all noise off."""


@dataclass(frozen=True)
class Dinov2BackboneConfig:
    """The ``dinov2`` backbone: DINOv2 through transformers, last-layer patch tokens. Weights are never downloaded."""

    variant: str = "vits14"
    """vits14 (facebook/dinov2-small, C = 384) or vitb14 (facebook/dinov2-base, C = 768)."""
    local_path: str = ""
    """Folder holding config.json and the weights (save_pretrained layout); empty: the Hugging Face cache only."""
    image_short_side_px: int = 448
    """The image is resized so its shorter side is about this, both sides multiples of 14 (pixels)."""
    batch_views: int = 1
    """Views run through the network at once (memory versus speed)."""


@dataclass(frozen=True)
class FeatureConfig:
    """Which backbone runs, and how its pixel features reach the cloud's points."""

    backbone: str = "synthetic"
    """Backbone name (see `naf-bench list`): synthetic (offline default) or dinov2."""
    synthetic: SyntheticBackboneConfig = field(default_factory=SyntheticBackboneConfig)
    """The synthetic stand-in backbone."""
    dinov2: Dinov2BackboneConfig = field(default_factory=Dinov2BackboneConfig)
    """The DINOv2 backbone."""
    normalise: bool = True
    """L2-normalise each point's feature after gathering (makes feature distances comparable across backbones)."""
    visibility_tolerance_m: float = 0.01
    """A point counts as seen by a view when its depth there matches the view's depth image within this (m)."""


@dataclass(frozen=True)
class SparseDFFConfig:
    """SparseDFF (Wang et al., 2023): cross-view pruning and a per-point refinement MLP trained with InfoNCE between views."""

    vote_radius_m: float = 0.1
    """A point votes for its nearest point in each other view when that point lies within this (m)."""
    keep_fraction: float = 0.8
    """Fraction of points kept by pruning, those with the most cross-view votes."""
    positive_radius_m: float = 0.01
    """Points of two different views closer than this form a positive pair for InfoNCE (m)."""
    temperature: float = 0.007
    """InfoNCE temperature on cosine similarities (SparseDFF's value)."""
    hidden_multiplier: int = 4
    """The refinement MLP is C -> hidden_multiplier * C -> C."""
    projection_dim: int = 64
    """Output size of the projection head used only for training."""
    pairs_per_step: int = 512
    """Positive pairs sampled per training step, one per distinct anchor point (the other pairs' partners are the negatives)."""
    iterations: int = 1000
    """Adam steps (steps): where held-out cross-view agreement peaks on monkey scenes; longer overfits 4 scenes (docs/sparsedff.md)."""
    learning_rate: float = 1e-3
    """Adam learning rate at the first step: beat the public code's 1e-4 at every measured length (docs/sparsedff.md)."""
    decay_every: int = 62
    """The learning rate is multiplied by decay_gamma after every this many steps (steps): iterations / 16, the public shape."""
    decay_gamma: float = 0.9
    """Factor of each learning-rate decay (the public code's 0.9, there every 5000 of 81,000 steps)."""
