"""Inverse-distance-weighted interpolation (paper Eq. 2) and farthest-point sampling.

``f(q) = sum_i w_i f_i / sum_i w_i`` with ``w_i = 1 / (|q - x_i|^2 + eps)``
over *every* point of the cloud, as the paper and SparseDFF's code do. The
pairwise weights are never held for all queries at once: queries are taken
in chunks of about ``chunk_pairs / N``, in the forward pass and again in a
hand-written backward pass (gradients to the queries, the points and the
features), so memory stays bounded however many queries are asked.
"""

from __future__ import annotations

import numpy as np
import torch

from naf_bench.fields.base import FeatureField
from naf_bench.fields.config import IDWConfig


def _weights(q: torch.Tensor, x_aug: torch.Tensor, eps: float) -> torch.Tensor:
    """1 / (|q - x|^2 + eps) for a chunk of queries (Q, 3) against augmented points (5, N)."""
    q_aug = torch.cat([q, (q * q).sum(1, keepdim=True), torch.ones_like(q[:, :1])], dim=1)
    w = q_aug @ x_aug  # squared distances through one matrix product
    return w.clamp_min_(0.0).add_(eps).reciprocal_()


def _augment(x: torch.Tensor) -> torch.Tensor:
    return torch.cat([-2.0 * x, torch.ones_like(x[:, :1]), (x * x).sum(1, keepdim=True)], dim=1).T.contiguous()


class _IDW(torch.autograd.Function):
    @staticmethod
    def forward(ctx, q, x, f, eps: float, chunk: int):
        centre = x.detach().mean(0)
        qc, xc = q.detach() - centre, x.detach() - centre  # small coordinates keep the distance product accurate
        x_aug = _augment(xc)
        f_aug = torch.cat([f.detach(), torch.ones_like(f[:, :1])], dim=1)
        out = torch.empty(len(q), f.shape[1] + 1, dtype=f.dtype, device=f.device)
        for s in range(0, len(q), chunk):
            out[s:s + chunk] = _weights(qc[s:s + chunk], x_aug, eps) @ f_aug
        total = out[:, -1:]
        result = out[:, :-1] / total
        ctx.save_for_backward(qc, xc, f, result, total)
        ctx.eps, ctx.chunk = eps, chunk
        return result

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        qc, xc, f, result, total = ctx.saved_tensors
        x_aug = _augment(xc)
        need_q, need_x, need_f = ctx.needs_input_grad[:3]
        grad_q = torch.zeros_like(qc) if need_q else None
        grad_x = torch.zeros_like(xc) if need_x else None
        grad_f = torch.zeros_like(f) if need_f else None
        g = grad / total  # (Q, C): dL/df_i / s_i
        g_dot_f = (g * result).sum(1, keepdim=True)
        for s in range(0, len(qc), ctx.chunk):
            sl = slice(s, s + ctx.chunk)
            w = _weights(qc[sl], x_aug, ctx.eps)
            if need_f:
                grad_f += w.T @ g[sl]
            if need_q or need_x:
                # dL/dw_ij = g_i . (f_j - f(q_i)); dw_ij/dq_i = -2 w_ij^2 (q_i - x_j)
                c = (g[sl] @ f.T - g_dot_f[sl]).mul_(w).mul_(w)
                row = c.sum(1, keepdim=True)
                if need_q:
                    grad_q[sl] = -2.0 * (qc[sl] * row - c @ xc)
                if need_x:
                    grad_x += 2.0 * (c.T @ qc[sl] - xc * c.sum(0)[:, None])
        return grad_q, grad_x, grad_f, None, None


def idw_interpolate(queries: torch.Tensor, points: torch.Tensor, features: torch.Tensor, eps_m2: float,
                    chunk_pairs: int = 1 << 19) -> torch.Tensor:
    """Eq. 2 at queries (Q, 3) over points (N, 3) with features (N, C): (Q, C), differentiable in all three."""
    if queries.ndim != 2 or queries.shape[1] != 3 or points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"idw_interpolate expects queries (Q, 3) and points (N, 3), got {tuple(queries.shape)} and {tuple(points.shape)}")
    if features.shape[0] != points.shape[0]:
        raise ValueError(f"{points.shape[0]} points but {features.shape[0]} feature rows")
    if eps_m2 <= 0:
        raise ValueError(f"IDW eps must be positive, got {eps_m2}")
    chunk = max(1, int(chunk_pairs) // max(1, len(points)))
    return _IDW.apply(queries, points, features, float(eps_m2), chunk)


def farthest_point_sampling(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of ``count`` points spread by greedy farthest-point sampling (all of them if fewer).

    The first point is the one farthest from the centroid, so the result does
    not depend on the order of the input points (barring exact ties). The
    indices come back sorted.
    """
    n = len(points)
    if count <= 0 or count >= n:
        return np.arange(n)
    p = points.astype(np.float64)
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = int(np.argmax(((p - p.mean(axis=0)) ** 2).sum(1)))
    nearest = ((p - p[chosen[0]]) ** 2).sum(1)
    for k in range(1, count):
        chosen[k] = int(np.argmax(nearest))
        np.minimum(nearest, ((p - p[chosen[k]]) ** 2).sum(1), out=nearest)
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
        w = _weights(points.to(self.points) - centre, _augment(self.points - centre), self.cfg.eps_m2)
        return w / w.sum(1, keepdim=True)


def thinned(points: np.ndarray, cfg: IDWConfig) -> np.ndarray:
    """Indices of the support points: all, or a farthest-point sample of ``max_support_points``."""
    return farthest_point_sampling(points, cfg.max_support_points) if cfg.max_support_points > 0 else np.arange(len(points))
