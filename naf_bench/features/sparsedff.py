"""SparseDFF's feature side (Wang et al., 2023): cross-view pruning and the per-point refinement MLP.

- Pruning: every point votes for its nearest point in each other view when
  that one lies within ``vote_radius_m``; the ``keep_fraction`` of points with
  the most votes survive (stray points seen by one camera only get none).
- Refinement: an MLP C -> 4C -> C applied to every point's own-view feature,
  trained with InfoNCE through a projection head (C -> projection_dim, unit
  length) so that points of two different views closer than
  ``positive_radius_m`` agree and other points do not (temperature 0.007, as
  SparseDFF). Positives are all such pairs, as in the public code
  (refinement/read.py there); Adam with the learning rate decayed
  exponentially in steps (refinement/train_linear_probe.py there), the
  schedule scaled to this benchmark by measurement (docs/sparsedff.md). The
  field then interpolates the refined features.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from naf_bench.features.config import SparseDFFConfig


def cross_view_votes(points: np.ndarray, view_ids: np.ndarray, radius_m: float) -> np.ndarray:
    """(N,) votes each point receives: one from each point of another view whose nearest point (in this view) it is, within ``radius_m``."""
    votes = np.zeros(len(points), dtype=np.int64)
    views = np.unique(view_ids)
    index_of = {v: np.flatnonzero(view_ids == v) for v in views}
    trees = {v: cKDTree(points[idx]) for v, idx in index_of.items()}
    for target in views:
        for voter in views:
            if voter == target:
                continue
            dist, nn_idx = trees[target].query(points[index_of[voter]], k=1, distance_upper_bound=radius_m)
            hit = np.isfinite(dist)
            np.add.at(votes, index_of[target][nn_idx[hit]], 1)
    return votes


def prune_by_votes(points: np.ndarray, view_ids: np.ndarray, cfg: SparseDFFConfig) -> np.ndarray:
    """Indices (sorted) of the ``keep_fraction`` of points with the most cross-view votes (ties: lower index first)."""
    if not 0.0 < cfg.keep_fraction <= 1.0:
        raise ValueError(f"sparsedff keep_fraction must lie in (0, 1], got {cfg.keep_fraction}")
    votes = cross_view_votes(points, view_ids, cfg.vote_radius_m)
    keep = max(1, int(round(cfg.keep_fraction * len(points))))
    order = np.lexsort((np.arange(len(points)), -votes))
    return np.sort(order[:keep])


def cross_view_pairs(points: np.ndarray, view_ids: np.ndarray, radius_m: float) -> np.ndarray:
    """(P, 2) int64 index pairs (i, j) of points in different views closer than ``radius_m`` (strictly): the positives.

    Every such pair, as SparseDFF's public code forms them (there by a dense
    distance matrix per view pair; here by a k-d tree per view pair, so the
    memory grows with the number of pairs, not with the product of the view
    sizes). Each unordered pair appears once, with ``i`` in the lower view id;
    rows sorted by (i, j).
    """
    pairs = []
    views = np.unique(view_ids)
    index_of = {v: np.flatnonzero(view_ids == v) for v in views}
    trees = {v: cKDTree(points[idx]) for v, idx in index_of.items()}
    for a_pos, a in enumerate(views):
        for b in views[a_pos + 1:]:
            near = trees[a].sparse_distance_matrix(trees[b], radius_m, output_type="ndarray")
            near = near[near["v"] < radius_m]
            pairs.append(np.stack([index_of[a][near["i"]], index_of[b][near["j"]]], axis=1))
    if not pairs:
        return np.zeros((0, 2), dtype=np.int64)
    out = np.concatenate(pairs).astype(np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def cross_view_agreement(points: np.ndarray, features: np.ndarray, view_ids: np.ndarray, radius_m: float,
                         hit_radius_m: float | None = None, chunk: int = 2048) -> float:
    """Fraction of points whose most similar point (cosine) in another view lies within ``hit_radius_m`` of them.

    Pooled over every ordered pair of views (A, B) and the points of A that
    have a true partner in B (a B point closer than ``radius_m``); NaN when no
    point has one. ``hit_radius_m`` defaults to ``radius_m``: the most
    similar point must itself be a true partner. 1.0: the features pick out
    the same surface spot across views.
    """
    hit_radius_m = radius_m if hit_radius_m is None else hit_radius_m
    f = features / np.maximum(np.linalg.norm(features, axis=1, keepdims=True), 1e-12)
    views = np.unique(view_ids)
    index_of = {v: np.flatnonzero(view_ids == v) for v in views}
    hits = total = 0
    for b in views:
        ib = index_of[b]
        tree_b, fb = cKDTree(points[ib]), f[ib].T
        for a in views:
            if a == b:
                continue
            ia = index_of[a]
            ia = ia[tree_b.query(points[ia], k=1)[0] < radius_m]  # A's points with a true partner in B
            for s in range(0, len(ia), chunk):
                rows = ia[s:s + chunk]
                best = ib[np.argmax(f[rows] @ fb, axis=1)]
                hits += int(np.count_nonzero(np.linalg.norm(points[best] - points[rows], axis=1) < hit_radius_m))
            total += len(ia)
    return hits / total if total else float("nan")


def learning_rate_at(step: int, cfg: SparseDFFConfig) -> float:
    """The learning rate of 0-based step ``step``: ``learning_rate * decay_gamma ** (step // decay_every)``."""
    return cfg.learning_rate * cfg.decay_gamma ** (step // cfg.decay_every)


class _ScenePairs:
    """One training scene's features and its positive pairs in both directions, grouped by anchor (for sampling)."""

    def __init__(self, points: np.ndarray, features: np.ndarray, pairs: np.ndarray, device: str):
        directed = np.concatenate([pairs, pairs[:, ::-1]])
        directed = directed[np.lexsort((directed[:, 1], directed[:, 0]))]
        anchors, start, count = np.unique(directed[:, 0], return_index=True, return_counts=True)
        self.n_pairs = len(pairs)
        self.features = torch.as_tensor(features, dtype=torch.float32, device=device)
        self.points = torch.as_tensor(points, dtype=torch.float32, device=device)
        self.partners = torch.as_tensor(directed[:, 1], device=device)
        self.anchors = torch.as_tensor(anchors, device=device)
        self.start = torch.as_tensor(start, device=device)
        self.count = torch.as_tensor(count, device=device)

    def sample(self, n: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """``n`` (at most the number of anchors) distinct anchors and one random true partner of each."""
        pick = torch.randperm(len(self.anchors), generator=generator)[:n].to(self.anchors.device)
        offset = (torch.rand(len(pick), generator=generator).to(self.anchors.device) * self.count[pick]).long()
        offset = torch.minimum(offset, self.count[pick] - 1)
        return self.anchors[pick], self.partners[self.start[pick] + offset]


def _init_linear(layer: nn.Linear, generator: torch.Generator) -> None:
    nn.init.kaiming_uniform_(layer.weight, a=5 ** 0.5, generator=generator)
    bound = 1.0 / layer.in_features ** 0.5
    nn.init.uniform_(layer.bias, -bound, bound, generator=generator)


class FeatureRefiner(nn.Module):
    """SparseDFF's refinement: MLP C -> hC -> C on each point, plus a training-only projection head."""

    def __init__(self, dim: int, hidden_multiplier: int, projection_dim: int, generator: torch.Generator):
        super().__init__()
        self.dim = dim
        self.mlp = nn.Sequential(nn.Linear(dim, hidden_multiplier * dim), nn.ReLU(), nn.Linear(hidden_multiplier * dim, dim))
        self.projection = nn.Sequential(nn.ReLU(), nn.Linear(dim, projection_dim))
        for m in self.modules():
            if isinstance(m, nn.Linear):
                _init_linear(m, generator)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """Refined features (..., C)."""
        return self.mlp(features)

    def project(self, features: torch.Tensor) -> torch.Tensor:
        """Unit-length projections (..., projection_dim) of raw features, for the contrastive loss."""
        return nn.functional.normalize(self.projection(self.mlp(features)), dim=-1)

    def constructor_args(self) -> dict:
        return {"dim": self.dim, "hidden_multiplier": self.mlp[0].out_features // self.dim,
                "projection_dim": self.projection[1].out_features}


def info_nce(a: torch.Tensor, b: torch.Tensor, temperature: float, ignore: torch.Tensor | None = None) -> torch.Tensor:
    """Symmetric InfoNCE of unit rows: row i of ``a`` should match row i of ``b`` among all rows of ``b``.

    ``ignore`` (B, B) bool, optional: off-diagonal entries left out of the
    negatives (true partners that happen to be in the batch).
    """
    logits = a @ b.T / temperature
    if ignore is not None:
        logits = logits.masked_fill(ignore & ~torch.eye(len(a), dtype=torch.bool, device=a.device), float("-inf"))
    labels = torch.arange(len(a), device=a.device)
    return 0.5 * (nn.functional.cross_entropy(logits, labels) + nn.functional.cross_entropy(logits.T, labels))


def _check_schedule(cfg: SparseDFFConfig) -> None:
    if cfg.iterations < 0 or cfg.pairs_per_step < 2:
        raise ValueError(f"sparsedff needs iterations >= 0 and pairs_per_step >= 2, got {cfg.iterations}, {cfg.pairs_per_step}")
    if cfg.learning_rate <= 0 or cfg.decay_every < 1 or not 0.0 < cfg.decay_gamma <= 1.0:
        raise ValueError(f"sparsedff needs learning_rate > 0, decay_every >= 1 and decay_gamma in (0, 1], got "
                         f"{cfg.learning_rate}, {cfg.decay_every}, {cfg.decay_gamma}")


def train_refiner(scenes: list[tuple[np.ndarray, np.ndarray, np.ndarray]], cfg: SparseDFFConfig,
                  generator: torch.Generator, device: str = "cpu",
                  on_step: Callable[[int, FeatureRefiner], None] | None = None) -> tuple[FeatureRefiner, dict]:
    """Train the refinement MLP on scenes given as (points (N, 3), own-view features (N, C), view ids (N,)).

    Positives: every pair of points of two different views closer than
    ``positive_radius_m`` (:func:`cross_view_pairs`). Each step draws one
    scene, ``pairs_per_step`` distinct anchor points of it that have a
    partner and one random partner of each (SparseDFF's sampling); the
    other rows' partners are the negatives, except those closer than
    ``positive_radius_m`` to the anchor. Adam, the learning rate multiplied by
    ``decay_gamma`` every ``decay_every`` steps (:func:`learning_rate_at`).
    ``on_step(k, refiner)``, if given, is called after each step k = 1, 2, ...

    Returns the refiner (eval mode) and its log: ``losses`` and
    ``learning_rates`` per step, ``pairs`` (positive pairs per training
    scene), ``iterations``, ``schedule`` (the settings and the final learning
    rate) and ``held_in_agreement`` (:func:`cross_view_agreement` on the
    training scenes, raw and refined features).
    """
    if not scenes:
        raise ValueError("sparsedff refinement needs at least one training scene")
    _check_schedule(cfg)
    dim = scenes[0][1].shape[1]
    refiner = FeatureRefiner(dim, cfg.hidden_multiplier, cfg.projection_dim, generator).to(device)
    data = []
    for points, features, view_ids in scenes:
        pairs = cross_view_pairs(points, view_ids, cfg.positive_radius_m)
        if len(pairs) >= 1:
            data.append(_ScenePairs(points, features, pairs, device))
    if not data:
        raise ValueError(f"no cross-view point pairs closer than {cfg.positive_radius_m} m in the training scenes")
    opt = torch.optim.Adam(refiner.parameters(), lr=cfg.learning_rate)
    losses, rates = [], []
    radius2 = cfg.positive_radius_m ** 2
    refiner.train()
    for step in range(cfg.iterations):
        lr = learning_rate_at(step, cfg)
        for group in opt.param_groups:
            group["lr"] = lr
        scene = data[int(torch.randint(len(data), (1,), generator=generator))]
        i, j = scene.sample(cfg.pairs_per_step, generator)
        # Partners of other rows that lie within the radius of this row's anchor are positives too: not negatives.
        ignore = torch.cdist(scene.points[i], scene.points[j]).square() < radius2
        loss = info_nce(refiner.project(scene.features[i]), refiner.project(scene.features[j]), cfg.temperature, ignore)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        rates.append(lr)
        if on_step is not None:
            on_step(step + 1, refiner)
    refiner.eval()
    raw, refined = [], []
    for points, features, view_ids in scenes:
        raw.append(cross_view_agreement(points, features, view_ids, cfg.positive_radius_m))
        refined.append(cross_view_agreement(points, refine(refiner, features, device), view_ids, cfg.positive_radius_m))
    log = {"losses": losses, "learning_rates": rates, "pairs": [d.n_pairs for d in data], "iterations": cfg.iterations,
           "schedule": {"optimiser": "adam", "learning_rate": cfg.learning_rate, "decay_every": cfg.decay_every,
                        "decay_gamma": cfg.decay_gamma, "pairs_per_step": cfg.pairs_per_step,
                        "final_learning_rate": learning_rate_at(max(cfg.iterations - 1, 0), cfg)},
           "held_in_agreement": {"raw": float(np.nanmean(raw)), "refined": float(np.nanmean(refined))}}
    return refiner, log


def refine(refiner: FeatureRefiner, features: np.ndarray, device: str = "cpu") -> np.ndarray:
    """Refined features (N, C) float32 of raw features (N, C), scaled to unit length like the raw ones."""
    with torch.no_grad():
        out = refiner(torch.as_tensor(features, dtype=torch.float32, device=device))
        return nn.functional.normalize(out, dim=-1).cpu().numpy()
