"""SparseDFF's feature side (Wang et al., 2023): cross-view pruning and the per-point refinement MLP.

- Pruning: every point votes for its nearest point in each other view when
  that one lies within ``vote_radius_m``; the ``keep_fraction`` of points with
  the most votes survive (stray points seen by one camera only get none).
- Refinement: an MLP C -> 4C -> C applied to every point's own-view feature,
  trained with InfoNCE through a projection head (C -> projection_dim, unit
  length) so that points of two different views closer than
  ``positive_radius_m`` agree and other points do not (temperature 0.007, as
  SparseDFF). The field then interpolates the refined features.
"""

from __future__ import annotations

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
    """(P, 2) index pairs (i, j), i < j, of points in different views closer than ``radius_m``: the positives.

    Each point of a view is paired with its nearest point in every other view
    (once per unordered view pair), when that one is close enough.
    """
    pairs = []
    views = np.unique(view_ids)
    for a_pos, a in enumerate(views):
        ia = np.flatnonzero(view_ids == a)
        for b in views[a_pos + 1:]:
            ib = np.flatnonzero(view_ids == b)
            dist, j = cKDTree(points[ib]).query(points[ia], k=1, distance_upper_bound=radius_m)
            hit = np.isfinite(dist)
            pairs.append(np.stack([ia[hit], ib[j[hit]]], axis=1))
    return np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)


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


def info_nce(a: torch.Tensor, b: torch.Tensor, temperature: float) -> torch.Tensor:
    """Symmetric InfoNCE of unit rows: row i of ``a`` should match row i of ``b`` among all rows of ``b``."""
    logits = a @ b.T / temperature
    labels = torch.arange(len(a), device=a.device)
    return 0.5 * (nn.functional.cross_entropy(logits, labels) + nn.functional.cross_entropy(logits.T, labels))


def train_refiner(scenes: list[tuple[np.ndarray, np.ndarray, np.ndarray]], cfg: SparseDFFConfig,
                  generator: torch.Generator, device: str = "cpu") -> tuple[FeatureRefiner, dict]:
    """Train the refinement MLP on scenes given as (points (N, 3), own-view features (N, C), view ids (N,)).

    Each step draws one scene, then ``pairs_per_step`` of its cross-view
    positive pairs; returns the refiner and a log (losses per step, pairs).
    """
    if not scenes:
        raise ValueError("sparsedff refinement needs at least one training scene")
    dim = scenes[0][1].shape[1]
    refiner = FeatureRefiner(dim, cfg.hidden_multiplier, cfg.projection_dim, generator).to(device)
    data = []
    for points, features, view_ids in scenes:
        pairs = cross_view_pairs(points, view_ids, cfg.positive_radius_m)
        if len(pairs) >= 2:
            data.append((torch.as_tensor(features, dtype=torch.float32, device=device), torch.as_tensor(pairs, device=device)))
    if not data:
        raise ValueError(f"no cross-view point pairs closer than {cfg.positive_radius_m} m in the training scenes")
    opt = torch.optim.Adam(refiner.parameters(), lr=cfg.learning_rate)
    losses = []
    for _ in range(cfg.iterations):
        scene = int(torch.randint(len(data), (1,), generator=generator))
        features, pairs = data[scene]
        pick = torch.randperm(len(pairs), generator=generator)[: cfg.pairs_per_step].to(device)
        i, j = pairs[pick, 0], pairs[pick, 1]
        # Swap the ends at random so neither side is always the lower-numbered view.
        flip = (torch.rand(len(pick), generator=generator) < 0.5).to(device)
        i, j = torch.where(flip, j, i), torch.where(flip, i, j)
        loss = info_nce(refiner.project(features[i]), refiner.project(features[j]), cfg.temperature)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    refiner.eval()
    return refiner, {"losses": losses, "pairs": [len(p) for _, p in data]}


def refine(refiner: FeatureRefiner, features: np.ndarray, device: str = "cpu") -> np.ndarray:
    """Refined features (N, C) float32 of raw features (N, C), scaled to unit length like the raw ones."""
    with torch.no_grad():
        out = refiner(torch.as_tensor(features, dtype=torch.float32, device=device))
        return nn.functional.normalize(out, dim=-1).cpu().numpy()
