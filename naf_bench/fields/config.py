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
    """The Neural Attention Field (paper Sec. 3.2-3.3): decoder sizes and self-supervised training.

    The decoder attends over the same support the IDW fields read
    (``fields.idw.max_support_points`` farthest points), so every method
    sees the same scene points. ``iterations`` and ``learning_rate`` come
    from the retrieval-vs-steps curve on held-out monkey scenes in
    docs/naf.md (``benchmarks/bench_naf_pretraining.py``, learning rates
    1e-3 to 3e-2, 300 steps): the training loss falls at every rate, but
    held-out keypoint retrieval stays within noise of IDW's at every step
    and retrieval between held-out scenes drifts slowly down from the
    neutral start (= IDW), faster at higher rates. There is no knee to pick,
    so the paper's 100 iterations are kept, at the smallest rate tried
    (1e-3), which drifts least.
    """

    anchor_points: int = 128
    """Farthest-point subset of the support that the hidden blocks attend to (the scene context)."""
    model_dim: int = 32
    """Width of the query and key tokens."""
    token_features: int = 8
    """Channels of the query token's input f_idw(q): the features are projected to this many before Eq. 2 is taken (the token's first layer is linear, so this is the paper's f_idw through it)."""
    key_dim: int = 8
    """Channels per head of the final attention's learned query-key similarity (the relative-position features come on top)."""
    query_group: int = 2048
    """Queries whose tokens are computed together (per-layer cost is per call; memory holds their (group, M) log-distances)."""
    heads: int = 1
    """Heads of the final attention over the support and of each hidden block; each final head has its own learned distance power g, a learned per-query mixture combines their weights."""
    layers: int = 0
    """Cross-attention blocks over the anchors refining the query token before the final attention (0: none; on the monkey scenes 1-2 blocks did not change held-out retrieval and cost 0.2-0.35 x DFF's query time, docs/naf.md)."""
    ffn_multiplier: int = 2
    """Feed-forward width of each block, in multiples of model_dim."""
    scale_min_m: float = 0.01
    """Shortest length scale of the hidden blocks' distance biases (m); the other heads' are spaced geometrically."""
    scale_max_m: float = 0.08
    """Longest length scale of the hidden blocks' distance biases (m)."""
    position_axes: str = "vertical"
    """Directions of the relative-position Fourier features of the final attention: "vertical" (world z only: the field is unchanged by turning the scene about the vertical), "all" (fixed spread 3D directions), "none" (position enters only through the distance bias)."""
    position_frequencies: int = 8
    """Fourier frequencies of the relative position x_j - q per direction set (0: none)."""
    wavelength_min_m: float = 0.02
    """Shortest wavelength of the relative-position features (m); the others are spaced geometrically."""
    wavelength_max_m: float = 0.4
    """Longest wavelength of the relative-position features (m)."""
    max_sharpness: float = 8.0
    """Largest power g the distance bias -g log(d^2 + eps) may learn (1 is Eq. 2); the learned similarities themselves are not bounded."""
    neutral_init: bool = True
    """Start with zero query projections (learned similarities 0, g = 1), so the untrained decoder is Eq. 2 over the support; off: Xavier-initialised query projections."""
    iterations: int = 100
    """Adam steps of self-supervised training (the paper's 100; see the class docstring)."""
    learning_rate: float = 1e-3
    """Adam learning rate (see the class docstring)."""
    keypoints_per_step: int = 128
    """Cyclic-MNN keypoints used as queries in each step (drawn from the training share of those that survived)."""
    mnn_fraction: float = 0.01
    """Cycle check: each keypoint must be among the k feature-nearest neighbours of its partner in the adjacent scene, k this share of the smaller support (at least 1): 20 of 2048 points, as 5 of 512 (0: strict mutual nearest neighbours)."""
    temperature: float = 0.05
    """InfoNCE temperature on cosine similarities of decoder outputs (paper Eq. 5)."""
    query_jitter_m: float = 0.01
    """Standard deviation of the offset added to keypoint queries in training, so the decoder learns the near-surface space the hand queries (m)."""
    heldout_fraction: float = 0.2
    """Share of the cyclic-MNN keypoints kept out of training; the training log reports their retrieval between scenes (decoder and plain IDW)."""
    retrieval_jitter_m: float = 0.005
    """Offset (standard deviation, m) of the held-out keypoint queries whose cross-scene retrieval the training log reports."""


@dataclass(frozen=True)
class DFFSharpConfig:
    """The ``dff_sharp`` control: IDW with weights 1 / (d^2 + eps)^p, the single power p learned by NAF's objective.

    The objective (keypoints, InfoNCE, batch, jitter, held-out share) is
    ``fields.naf``'s, so the two differ only in what is learned.
    """

    initial_power: float = 1.0
    """The power p before training (1 is Eq. 2)."""
    iterations: int = 100
    """Adam steps."""
    learning_rate: float = 0.05
    """Adam learning rate of p (one scalar: a larger step than the decoder's)."""


@dataclass(frozen=True)
class NAFIDWResidualConfig:
    """The ``naf_idw_residual`` control (the first NAF decoder, kept to measure the paper's decoder against):
    IDW weights over 512 key points times a learned, bounded factor exp(s_j) with a learned sharpness."""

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
class BakeConfig:
    """A field sampled once onto lazily filled grids and read by trilinear interpolation (:mod:`naf_bench.fields.baked`).

    During a trial the field is a fixed function of position (scene and networks do not change while the hand
    moves), so each grid node is computed once, the first time a query needs it, and every later query near it
    is read from the grid. Four levels, finest first: a query takes the finest level whose band around the
    support holds it; outside the coarse box the exact field answers. The numbers come from the accuracy
    benchmark in docs/speed.md (``benchmarks/bench_bake_accuracy.py``).
    """

    enabled: bool = True
    """Answer the optimiser's queries from the baked grids (off: the exact field at every query)."""
    finest_spacing_m: float = 0.002
    """Node spacing of the finest grid (m): half the cloud's voxel, where the fields peak at their support points."""
    finest_band_m: float = 0.01
    """The finest grid covers the cells within this distance of a support point (m, per axis; 0: no finest grid)."""
    fine_spacing_m: float = 0.004
    """Node spacing of the fine grid (m): the cloud's 4 mm voxel."""
    fine_band_m: float = 0.03
    """The fine grid covers the cells within this distance of a support point (m, per axis)."""
    mid_spacing_m: float = 0.01
    """Node spacing of the middle grid (m)."""
    mid_band_m: float = 0.12
    """The middle grid covers the cells within this distance of a support point (m, per axis)."""
    coarse_spacing_m: float = 0.02
    """Node spacing of the coarse grid (m)."""
    margin_m: float = 0.6
    """The coarse grid covers the support's bounding box grown by this much on every side (m): the hands' starts
    (palms at most 0.3 m from the cloud's centre) and their reach; beyond it the exact field answers."""
    nodes_per_call: int = 16384
    """Grid nodes evaluated by one call of the exact field while baking (bounds memory)."""


@dataclass(frozen=True)
class FieldsConfig:
    """Every field kind's settings and where pre-trained weights are cached."""

    idw: IDWConfig = field(default_factory=IDWConfig)
    """Inverse-distance weighting (DFF, SparseDFF, and NAF's query feature)."""
    sparsedff: SparseDFFConfig = field(default_factory=SparseDFFConfig)
    """SparseDFF pruning and refinement."""
    naf: NAFConfig = field(default_factory=NAFConfig)
    """The Neural Attention Field."""
    naf_idw_residual: NAFIDWResidualConfig = field(default_factory=NAFIDWResidualConfig)
    """The naf_idw_residual control (IDW weights times a bounded learned factor over 512 key points)."""
    dff_sharp: DFFSharpConfig = field(default_factory=DFFSharpConfig)
    """The dff_sharp control (IDW with a learned power, no attention)."""
    bake: BakeConfig = field(default_factory=BakeConfig)
    """The test scene's field baked onto grids for the hand optimisation (every field kind alike)."""
    cache_dir: str | None = None
    """Folder of cached pre-trained decoders and refiners (keyed by a hash of scenes and settings); None: $NAF_BENCH_CACHE_DIR, else $XDG_CACHE_HOME/naf-bench, else ~/.cache/naf-bench; "" disables caching."""
