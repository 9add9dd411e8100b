"""Inverse-distance-weighted interpolation (paper Eq. 2) and farthest-point sampling.

``f(q) = sum_i w_i f_i / sum_i w_i`` with ``w_i = 1 / (|q - x_i|^2 + eps)``
over *every* point of the cloud, as the paper and SparseDFF's code do.
Queries are taken in chunks of about ``chunk_pairs / N`` (cache-sized
products), in the forward pass and in a hand-written backward pass
(gradients to the queries, the points and the features). The forward pass
keeps the chunks' weights for the backward pass while the whole query x
point matrix has at most :data:`KEEP_WEIGHTS_PAIRS` pairs (10 hands x 500
points x 2048 support points: 40 MB), and recomputes them beyond, so memory
stays bounded however many queries are asked. :func:`idw_reference` is the
same Eq. 2 written out densely (SparseDFF's way), the reference the fast
path is tested and timed against (tests/test_fast_paths.py,
benchmarks/bench_trial.py).
"""

from __future__ import annotations

import numpy as np
import torch

from naf_bench.fields.base import FeatureField
from naf_bench.fields.config import IDWConfig


KEEP_WEIGHTS_PAIRS = 1 << 24
"""The forward pass keeps every chunk's (chunk, N) weights for the backward pass when the whole query x point
matrix has at most this many pairs (64 MB in float32); larger problems recompute them chunk by chunk."""


def _augment(x: torch.Tensor, eps: float = 0.0) -> torch.Tensor:
    """(5, N) so that ``[q, |q|^2, 1] @ it = |q - x|^2 + eps`` for points x (N, 3)."""
    return torch.cat([-2.0 * x, torch.ones_like(x[:, :1]), (x * x).sum(1, keepdim=True) + eps], dim=1).T.contiguous()


def _query_aug(q: torch.Tensor) -> torch.Tensor:
    return torch.cat([q, (q * q).sum(1, keepdim=True), torch.ones_like(q[:, :1])], dim=1)


def _weights(q: torch.Tensor, x_aug: torch.Tensor, eps: float) -> torch.Tensor:
    """1 / (|q - x|^2 + eps) for a chunk of queries (Q, 3) against ``_augment(x, eps)`` (5, N): squared distances
    through one matrix product, then two in-place passes (the product can round below eps at a point)."""
    return (_query_aug(q) @ x_aug).clamp_min_(eps).reciprocal_()


class _IDW(torch.autograd.Function):
    """Eq. 2 in query chunks with a hand-written backward: per chunk, one product for the distances, two in-place
    passes for the weights and one product with [F, 1] forward; one product with the bias folded in, two in-place
    passes and one thin product backward (the fewest passes over the (chunk, N) pairs we found)."""

    @staticmethod
    def forward(ctx, q, x, f, eps: float, chunk: int):
        centre = x.detach().mean(0)
        qc, xc = q.detach() - centre, x.detach() - centre  # small coordinates keep the distance product accurate
        x_aug = _augment(xc, eps)
        f_aug = torch.cat([f.detach(), torch.ones_like(f[:, :1])], dim=1)
        out = torch.empty(len(q), f.shape[1] + 1, dtype=f.dtype, device=f.device)
        keep = len(q) * len(x) <= KEEP_WEIGHTS_PAIRS
        kept = []
        for s in range(0, len(q), chunk):
            w = _weights(qc[s:s + chunk], x_aug, eps)
            torch.mm(w, f_aug, out=out[s:s + chunk])
            if keep:
                kept.append(w)
        total = out[:, -1:]
        result = out[:, :-1] / total
        ctx.save_for_backward(qc, xc, f, result, total, x_aug)
        ctx.eps, ctx.chunk, ctx.kept = eps, chunk, kept
        return result

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        qc, xc, f, result, total, x_aug = ctx.saved_tensors
        kept, ctx.kept = ctx.kept, None
        need_q, need_x, need_f = ctx.needs_input_grad[:3]
        grad_q = torch.empty_like(qc) if need_q else None
        grad_x = torch.zeros_like(xc) if need_x else None
        grad_f = torch.zeros_like(f) if need_f else None
        g = grad / total  # (Q, C): dL/df_i / s_i
        neg_g_dot_f = -(g * result).sum(1, keepdim=True)
        f_t = f.T.contiguous()
        x_one = torch.cat([xc, torch.ones_like(xc[:, :1])], dim=1).T.contiguous()  # (4, N)
        for k, s in enumerate(range(0, len(qc), ctx.chunk)):
            sl = slice(s, s + ctx.chunk)
            w = kept[k] if kept else _weights(qc[sl], x_aug, ctx.eps)
            if need_f:
                grad_f += w.T @ g[sl]
            if need_q or need_x:
                # dL/dw_ij = g_i . (f_j - f(q_i)); dw_ij/dq_i = -2 w_ij^2 (q_i - x_j)
                c = torch.addmm(neg_g_dot_f[sl], g[sl], f_t).mul_(w).mul_(w)
                if need_q:
                    cx = (x_one @ c.T).T  # [sum_j c_ij x_j, sum_j c_ij]; the long dimension inside is faster
                    grad_q[sl] = -2.0 * (qc[sl] * cx[:, 3:] - cx[:, :3])
                if need_x:
                    grad_x += 2.0 * (c.T @ qc[sl] - xc * c.sum(0)[:, None])
        return grad_q, grad_x, grad_f, None, None


def idw_interpolate(queries: torch.Tensor, points: torch.Tensor, features: torch.Tensor, eps_m2: float,
                    chunk_pairs: int = 1 << 19) -> torch.Tensor:
    """Eq. 2 at queries (Q, 3) over points (N, 3) with features (N, C): (Q, C), differentiable in all three.

    The fast path every field uses: exact (no neighbour cut-off), float32, within float32 rounding of
    :func:`idw_reference` (tests/test_fast_paths.py states the tolerance)."""
    if queries.ndim != 2 or queries.shape[1] != 3 or points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"idw_interpolate expects queries (Q, 3) and points (N, 3), got {tuple(queries.shape)} and {tuple(points.shape)}")
    if features.shape[0] != points.shape[0]:
        raise ValueError(f"{points.shape[0]} points but {features.shape[0]} feature rows")
    if eps_m2 <= 0:
        raise ValueError(f"IDW eps must be positive, got {eps_m2}")
    chunk = max(1, int(chunk_pairs) // max(1, len(points)))
    return _IDW.apply(queries, points, features, float(eps_m2), chunk)


def idw_reference(queries: torch.Tensor, points: torch.Tensor, features: torch.Tensor, eps_m2: float) -> torch.Tensor:
    """Eq. 2 written out densely, as SparseDFF's public code computes it: every point, every feature channel, the
    whole (Q, N) weight matrix held at once and differentiated by autograd. The reference the fast path is checked
    and timed against (pass float64 for a reference free of rounding)."""
    d2 = ((queries[:, None, :] - points[None]) ** 2).sum(-1)
    w = 1.0 / (d2 + eps_m2)
    return (w / w.sum(1, keepdim=True)) @ features


def farthest_point_sampling(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` points spread by greedy farthest-point sampling (all of them if fewer).

    The first point is the one farthest from the centroid, so the result does
    not depend on the order of the input points (barring exact ties); this is
    why it is not Open3D's farthest-point sampler, which starts at the first
    input point (and Open3D is not a dependency: see
    :mod:`naf_bench.sensing.pointcloud`). The indices come back sorted.
    """
    n = len(points)
    if count <= 0 or count >= n:
        return np.arange(n)
    p = points.astype(np.float64)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = int(np.argmax(((p - p.mean(axis=0)) ** 2).sum(1)))
    # Squared distances as (dx^2 + dy^2) + dz^2 over contiguous columns into buffers kept for the whole loop: the
    # same sums, in the same order, as ((p - c) ** 2).sum(1), without allocating three arrays per point chosen.
    columns = [np.ascontiguousarray(p[:, a]) for a in range(3)]
    nearest, d2, term = np.empty(n), np.empty(n), np.empty(n)

    def squared_distances(c: int, out: np.ndarray) -> np.ndarray:
        np.subtract(columns[0], columns[0][c], out=out)
        np.multiply(out, out, out=out)
        for col in columns[1:]:
            np.subtract(col, col[c], out=term)
            np.multiply(term, term, out=term)
            np.add(out, term, out=out)
        return out

    squared_distances(chosen[0], nearest)
    for k in range(1, count):
        chosen[k] = int(np.argmax(nearest))
        np.minimum(nearest, squared_distances(chosen[k], d2), out=nearest)
    return np.sort(chosen)


class IDWField(FeatureField):
    """Inverse-distance weighting (paper Eq. 2) over every support point."""

    def __init__(self, points: np.ndarray, features: np.ndarray, cfg: IDWConfig, device: str = "cpu"):
        if len(points) == 0:
            raise ValueError("an IDW field needs at least one point")
        self.device = torch.device(device)
        self.cfg = cfg
        self.support_points = np.asarray(points, dtype=np.float32)
        self.points = torch.as_tensor(self.support_points, device=self.device)
        self.features = torch.as_tensor(np.asarray(features, dtype=np.float32), device=self.device)
        self.dim = int(self.features.shape[1])

    def query(self, points: torch.Tensor) -> torch.Tensor:
        return idw_interpolate(points, self.points, self.features, self.cfg.eps_m2, self.cfg.chunk_pairs)

    def weights(self, points: torch.Tensor) -> torch.Tensor:
        centre = self.points.mean(0)
        w = _weights(points.to(self.points) - centre, _augment(self.points - centre, self.cfg.eps_m2), self.cfg.eps_m2)
        return w / w.sum(1, keepdim=True)


def thinned(points: np.ndarray, cfg: IDWConfig) -> np.ndarray:
    """Indices of the support points: all, or a farthest-point sample of ``max_support_points``."""
    return farthest_point_sampling(points, cfg.max_support_points) if cfg.max_support_points > 0 else np.arange(len(points))
