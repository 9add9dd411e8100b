"""Settings of the field stage: interpolation, the NAF decoder and its training, the pre-training cache."""

from __future__ import annotations

from dataclasses import dataclass, field

from naf_bench.features.config import SparseDFFConfig


@dataclass(frozen=True)
class IDWConfig:
    """Inverse-distance weighting over a cloud, w = 1 / (d^2 + eps) (paper Eq. 2)."""

    eps_m2: float = 1e-8
    """Added to squared distances so weights stay finite at a point (m^2); a point's own feature dominates there."""
    max_support_points: int = 2048
    """Clouds larger than this are thinned by farthest-point sampling before interpolation; 0 keeps all points."""
    chunk_pairs: int = 1 << 19
    """Query-point x cloud-point pairs held in memory at once (bounds memory; forward and backward)."""


@dataclass(frozen=True)
class NAFConfig:
    """The Neural Attention Field: decoder sizes and self-supervised training (paper Sec. 3.2-3.3)."""

    key_points: int = 512
    """Scene points kept (farthest-point sampling) as the decoder's keys and values."""
    anchor_points: int = 128
    """Farthest-point subset of the key points that the hidden blocks attend to (the scene context)."""
    model_dim: int = 32
    """Width of the query and key tokens."""
    heads: int = 2
    """Attention heads of each hidden block; head h's distance bias has its own length scale."""
    layers: int = 2
    """Cross-attention blocks over the anchors refining the query token before the final attention."""
    ffn_multiplier: int = 2
    """Feed-forward width of each block, in multiples of model_dim."""
    scale_min_m: float = 0.01
    """Shortest length scale of the heads' distance biases (m); the others are spaced geometrically."""
    scale_max_m: float = 0.08
    """Longest length scale of the heads' distance biases (m)."""
    max_similarity: float = 2.0
    """Bound on the final attention's learned logits |s_j| (how far it may re-weight Eq. 2's weights; 0 leaves only the learned sharpness)."""
    use_coordinates: bool = False
    """Append raw world coordinates to query and key tokens (the paper's literal [q, f], [X, F]); off: position enters only through distances, so the field is invariant to moving the scene."""
    iterations: int = 100
    """Adam steps of self-supervised training (the paper's 100)."""
    learning_rate: float = 3e-3
    """Adam learning rate."""
    keypoints_per_step: int = 128
    """Cyclic-MNN keypoints used as queries in each step (drawn from all that survived)."""
    mnn_k: int = 5
    """Cycle check: each keypoint must be among the k feature-nearest neighbours of its partner in the adjacent scene (1: strict mutual nearest neighbours)."""
    temperature: float = 0.05
    """InfoNCE temperature on cosine similarities of decoder outputs (paper Eq. 5)."""
    query_jitter_m: float = 0.01
    """Standard deviation of the offset added to keypoint queries in training, so the decoder learns the near-surface space the hand queries (m)."""


@dataclass(frozen=True)
class FieldsConfig:
    """Every field kind's settings and where pre-trained weights are cached."""

    idw: IDWConfig = field(default_factory=IDWConfig)
    """Inverse-distance weighting (DFF, SparseDFF, and NAF's query feature)."""
    sparsedff: SparseDFFConfig = field(default_factory=SparseDFFConfig)
    """SparseDFF pruning and refinement."""
    naf: NAFConfig = field(default_factory=NAFConfig)
    """The Neural Attention Field."""
    cache_dir: str | None = None
    """Folder of cached pre-trained decoders and refiners (keyed by a hash of scenes and settings); None: $NAF_BENCH_CACHE_DIR, else $XDG_CACHE_HOME/naf-bench, else ~/.cache/naf-bench; "" disables caching."""
