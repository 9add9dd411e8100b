"""The Neural Attention Field (paper Sec. 3.2-3.3): cross-attention from a query point to the scene points.

``f_D(q) = sum_j a_j(q) f_j``: the IDW weights of Eq. 2 are replaced by the
weights of a transformer decoder's cross-attention ``D(keys=[X, F],
query=[q, f_idw(q)], values=F)``. The values are the raw features, so the
field stays a convex combination of scene features (the same space the demo
features live in), and it is smooth in q (no neighbour search, no cut-offs).

Support
-------
The decoder attends over the *same* support the IDW fields read:
``thinned(scene.points, fields.idw)``, the ``max_support_points`` (2048)
farthest points (:func:`naf_bench.fields.idw.thinned`). DFF, SparseDFF,
``dff_sharp`` and NAF therefore interpolate from one stated, equal support;
the cyclic-MNN keypoints of pre-training are found on it too.

Design (the paper gives no layer sizes; these are ours)
-------------------------------------------------------
- **Query token** from ``f_idw(q)`` (Eq. 2 over the support) and how close q
  is to the cloud (the log of its total IDW weight). The token's first layer
  is linear, so it is applied to the features before interpolating
  (``IDW(F W) = IDW(F) W``): the weighted sum runs over ``model_dim``
  channels instead of C, in the same pass over the (Q, M) distances as the
  final attention's bias.
- **Hidden blocks** (``layers``, none by default): the token attends to
  ``anchor_points`` farthest points of the support (feature tokens,
  per-head distance biases ``-g log(d^2 + l_h^2)``), so it can read what
  surrounds q before choosing where to look. They are translation and
  rotation invariant (distances only). On the monkey scenes they did not
  change held-out retrieval and cost 0.2-0.35 x DFF's query time, so the
  default decoder is the single cross-attention layer below.
- **Final attention** over all M support points, per head h:
  ``logit_hj = <Wq t, Wk k_j> / sqrt(key_dim) + r_h(q, x_j - q) - g_h log(|q - x_j|^2 + eps)``
  with the query token t, key tokens ``k_j`` from the features (an MLP),
  a relative-position term ``r_h`` and the distance bias (the appendix:
  distances weight the keys and queries) whose power g_h (one learned
  scalar per head, starting at 1, at most ``max_sharpness``) makes it Eq.
  2's inverse-distance weight when everything else is 0. The learned
  similarities are **not** bounded. Heads are mixed by learned per-query
  weights (softmax over heads), which keeps a convex combination.
- **Positions enter relative to the query**, so translating scene and
  queries together leaves the field unchanged: Fourier features of
  ``x_j - q`` factorise, ``cos(w.(x_j - q)) = cos(w.x_j) cos(w.q) + sin(w.x_j)
  sin(w.q)``; the key side carries ``[cos(w.x_j), sin(w.x_j)]`` and the query
  side the coefficients (alpha, beta) predicted from the token, rotated by
  ``w.q``, so ``r_h = sum_w alpha cos(w.(x_j - q)) + beta sin(w.(x_j - q))``
  costs one extra column block of the logit product (no (Q, M, 3) tensor).
  With ``position_axes="vertical"`` (default) the frequencies point along
  world z only: objects stand upright with random headings, so the field is
  also unchanged by turning the scene about the vertical, while "above" and
  "below" stay distinguishable; "all" uses fixed 3D directions (not
  rotation invariant), "none" leaves only distances. Coordinates are
  centred on the support's mean for float32 accuracy; the centre moves with
  the scene, so nothing absolute remains.
- **Neutral start** (``neutral_init``): zero query projections and g = 1
  make the untrained decoder exactly Eq. 2 over the support; training moves
  it from there.
- **Cost**: two hand-written autograd functions (:class:`DistanceIDW`,
  :class:`BiasedAttention`) do every (Q, M) operation (distances, logs, IDW
  of the token's features, logits, softmax, the value product) in a few
  passes, sharing the log-distances between the token and the bias; the
  (Q, M) passes go in chunks of about ``fields.idw.chunk_pairs / M``
  queries and the small per-query layers over ``query_group`` queries at a
  time, so forward memory is bounded. Each chunk keeps its (Q, M)
  log-distances, IDW weights and attention for backward. Forward + backward
  of 10 x 500 hand points on 2048 support points cost about 2.8 x DFF's in a
  bare query loop and a trial about 2.0 x DFF's in CPU time
  (benchmarks/bench_fields.py, docs/naf.md, 2026-12-17): the (Q, M) passes
  that no exact rewrite removes (the log-distance bias, the logit product,
  the softmax, the token's IDW and their gradients) cost 2.2 x DFF's timed
  alone, so the 1.5 x budget is out of reach for these operations (a fused
  buffer-reusing variant was measured and was not faster in a trial).
  The 10 hands' queries go through these passes together, as one batch.

Training (no demos)
-------------------
Cyclic mutual-nearest-neighbour keypoints (:func:`cyclic_mnn`) across the
pre-training scenes' supports from the raw features; ``heldout_fraction``
of them are kept out. Each step the decoder is queried at a batch of the
rest (jittered by ``query_jitter_m``) in every scene, and InfoNCE (Eq. 5)
keeps keypoint k of scene i closest to keypoint k of every other scene. The
log reports the held-out keypoints' cross-scene retrieval for the decoder
and for plain IDW on the same support. With a single scene, its cloud is
split at random into two halves that play two scenes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import nn
from torch.autograd.function import once_differentiable

from naf_bench.errors import NafBenchError
from naf_bench.features.backproject import SceneFeatures
from naf_bench.fields.base import FeatureField, FieldKind, Pretrained
from naf_bench.fields.config import FieldsConfig, IDWConfig, NAFConfig
from naf_bench.fields.idw import farthest_point_sampling, idw_interpolate, thinned
from naf_bench.fields.registry import FIELDS

POSITION_AXES = ("vertical", "all", "none")


def _init(module: nn.Module, generator: torch.Generator) -> None:
    """Xavier-uniform weights and zero biases from an explicit generator (no global RNG)."""
    for m in module.modules():
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight, generator=generator)
            if m.bias is not None:
                nn.init.zeros_(m.bias)


def _inverse_softplus(y: float) -> float:
    return math.log(math.expm1(y))


def squared_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(A, B) squared distances between rows of a (A, 3) and b (B, 3), never negative; differentiable."""
    centre = b.detach().mean(0)
    a, b = a - centre, b - centre
    return ((a * a).sum(1, keepdim=True) + (b * b).sum(1) - 2.0 * a @ b.T).clamp_min(0.0)


class AttentionBlock(nn.Module):
    """Query tokens attend to every anchor token with a per-head distance bias; then a feed-forward layer."""

    def __init__(self, dim: int, heads: int, ffn_multiplier: int):
        super().__init__()
        if dim % heads:
            raise NafBenchError(f"naf model_dim ({dim}) must be divisible by heads ({heads})")
        self.heads, self.head_dim = heads, dim // heads
        self.norm = nn.LayerNorm(dim)
        self.to_q = nn.Linear(dim, dim)
        self.to_kv = nn.Linear(dim, 2 * dim)
        self.out = nn.Linear(dim, dim)
        self.ffn_norm = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, ffn_multiplier * dim), nn.GELU(), nn.Linear(ffn_multiplier * dim, dim))

    def project_anchors(self, tokens: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Keys and values (H, A, Dh) of the anchor tokens (A, D), computed once a scene."""
        k, v = self.to_kv(tokens).reshape(len(tokens), 2, self.heads, self.head_dim).permute(1, 2, 0, 3)
        return k, v

    def forward(self, h: torch.Tensor, kv: tuple[torch.Tensor, torch.Tensor], bias: torch.Tensor) -> torch.Tensor:
        """h (Q, D) attends to the anchors' keys and values (H, A, Dh) with additive bias (H, Q, A)."""
        q = self.to_q(self.norm(h)).reshape(len(h), self.heads, self.head_dim).transpose(0, 1)  # (H, Q, Dh)
        att = torch.softmax(torch.baddbmm(bias, q, kv[0].transpose(1, 2), alpha=1.0 / math.sqrt(self.head_dim)), dim=-1)
        h = h + self.out(torch.bmm(att, kv[1]).transpose(0, 1).reshape(len(h), -1))
        return h + self.ffn(self.ffn_norm(h))


# ---------------------------------------------------------------- the (Q, M) passes, by hand


def _matmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a (Q, M) @ b (M, K); for few columns as (b^T a^T)^T, which BLAS runs several times faster on CPU."""
    return (b.T @ a.T).T if b.shape[1] <= 12 else a @ b


def augmented_points(xc: torch.Tensor, eps: float) -> torch.Tensor:
    """(5, M) so that ``[q, |q|^2, 1] @ it = |q - x|^2 + eps`` for centred points xc (M, 3)."""
    return torch.cat([-2.0 * xc, torch.ones_like(xc[:, :1]), (xc * xc).sum(1, keepdim=True) + eps], dim=1).T.contiguous()


class DistanceIDW(torch.autograd.Function):
    """Log-distances and Eq. 2 of some per-point features, in one pass over the (Q, M) pairs.

    Inputs: centred queries qc (Q, 3), ``augmented_points`` (5, M), the
    centred points xc (M, 3), features with a column of ones P (M, K + 1),
    eps. Outputs: ``log(|q - x|^2 + eps)`` (Q, M), the IDW of the K feature
    columns (Q, K) and the log of the total IDW weight (Q, 1). Gradients
    reach qc and P (never the points).
    """

    @staticmethod
    def forward(ctx, qc, x_aug, xc, p_aug, eps: float):
        q_aug = torch.cat([qc, (qc * qc).sum(1, keepdim=True), torch.ones_like(qc[:, :1])], dim=1)
        d2e = (q_aug @ x_aug).clamp_min_(eps)  # |q - x|^2 + eps (the product can round below 0 at a point)
        w = torch.reciprocal(d2e)
        ld = d2e.log_()
        pw = _matmul(w, p_aug)
        total = pw[:, -1:]
        fp = pw[:, :-1] / total
        ctx.save_for_backward(qc, xc, p_aug, w, fp, total)
        return ld, fp, total.log()

    @staticmethod
    @once_differentiable
    def backward(ctx, d_ld, d_fp, d_lt):
        qc, xc, p_aug, w, fp, total = ctx.saved_tensors
        need_q, need_p = ctx.needs_input_grad[0], ctx.needs_input_grad[3]
        if d_fp is None:
            d_fp = torch.zeros_like(fp)
        g = d_fp / total
        s = -(g * fp).sum(1, keepdim=True)
        if d_lt is not None:
            s = s + d_lt / total
        d_pw = torch.cat([g, s], dim=1)  # dL/d(w @ p_aug), (Q, K + 1)
        grad_q = grad_p = None
        if need_p:
            grad_p = (d_pw.T @ w).T
        if need_q:
            # dL/dw_j = d_pw . p_aug_j; d w / d d2e = -w^2, d ld / d d2e = w; d d2e / d q = 2 (q - x_j)
            c = (d_pw @ p_aug.T).contiguous()
            if d_ld is not None:
                c = torch.addcmul(d_ld, c, w, value=-1.0, out=c)  # d_ld - w dw, into dw's buffer
            else:
                c.mul_(w).neg_()
            c.mul_(w)
            # c @ [x, 1] as ([x, 1]^T c^T)^T: BLAS is several times faster with the long dimension inside
            cx = (torch.cat([xc, torch.ones_like(xc[:, :1])], dim=1).T @ c.T).T
            grad_q = 2.0 * (qc * cx[:, 3:] - cx[:, :3])
        return grad_q, None, None, grad_p, None


class BiasedAttention(torch.autograd.Function):
    """Softmax attention with a power-of-distance bias over M points, heads mixed, values F: (Q, C).

    ``A_h = softmax_j(<qv_h, k_hj> - g_h log(d^2 + eps))`` and the output
    ``(sum_h pi_h A_h) @ F``. Inputs: ld (Q, M), qv (H, Q, K) or None (no
    learned similarity), keys (H, M, K) or None, g (H,) one power per head,
    pi (H, Q) or None (one head), values (M, C). Gradients reach ld, qv,
    keys, g and pi (the values are the scene's raw features).
    """

    @staticmethod
    def forward(ctx, ld, qv, keys, g, pi, values):
        heads = g.shape[0]
        if qv is not None and heads == 1:  # one head: product and bias in one call
            logits = torch.addmm(ld, qv[0], keys[0].T, beta=-float(g[0]))[None]
        elif qv is not None:
            logits = torch.bmm(qv, keys.transpose(1, 2)).addcmul_(g[:, None, None], ld[None], value=-1.0)
        else:
            logits = ld[None] * (-g[:, None, None])
        att = torch.softmax(logits, dim=-1)
        del logits
        out = (att[0] if pi is None else _mix(att, pi)) @ values
        ctx.save_for_backward(ld, qv, keys, g, pi, values, att, out)
        return out

    @staticmethod
    @once_differentiable
    def backward(ctx, d_out):
        ld, qv, keys, g, pi, values, att, out = ctx.saved_tensors
        need_ld, need_qv, need_k, need_g, need_pi = ctx.needs_input_grad[:5]
        heads = att.shape[0]
        d_mixed = d_out @ values.T  # (Q, M)
        tmp = None if heads == 1 else torch.empty_like(d_mixed)
        d_ld = None
        d_qv, d_k, d_g, d_pi = [], [], [], []
        for h in range(heads):
            a = att[h]
            if heads == 1:  # sum_j a_j (d_out . f_j) = d_out . out: no (Q, M) pass
                r = (d_out * out).sum(1, keepdim=True)
                dl = d_mixed.sub_(r).mul_(a)  # softmax backward, in place
            else:
                r = torch.mul(a, d_mixed, out=tmp).sum(1, keepdim=True)
                dl = torch.sub(d_mixed, r, out=tmp).mul_(a).mul_(pi[h][:, None])
                d_pi.append(r[:, 0])
            if need_qv:
                d_qv.append(_matmul(dl, keys[h]))
            if need_k:
                d_k.append(_matmul(dl.T, qv[h]))
            if need_g:
                d_g.append(-torch.dot(dl.reshape(-1), ld.reshape(-1)))
            if need_ld:
                if heads == 1:
                    d_ld = dl.mul_(-float(g[h]))  # dl is a fresh buffer (d_mixed): scale it in place
                else:
                    d_ld = dl * (-g[h]) if d_ld is None else d_ld.add_(dl, alpha=-float(g[h]))
        return (d_ld, torch.stack(d_qv) if need_qv else None, torch.stack(d_k) if need_k else None,
                torch.stack(d_g) if need_g else None, torch.stack(d_pi) if need_pi else None, None)


def _mix(att: torch.Tensor, pi: torch.Tensor) -> torch.Tensor:
    out = att[0] * pi[0][:, None]
    for h in range(1, att.shape[0]):
        out.addcmul_(att[h], pi[h][:, None])
    return out


def _rowdot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise dot products (Q, 1) of two (Q, M) tensors (a fused multiply-sum is the fastest on CPU)."""
    return (a * b).sum(1, keepdim=True)


# ---------------------------------------------------------------- the decoder


def position_frequencies(cfg: NAFConfig) -> torch.Tensor:
    """(P, 3) angular frequencies (rad/m) of the relative-position features; none for "none" or 0 frequencies.

    Wavelengths are spaced geometrically from ``wavelength_min_m`` to
    ``wavelength_max_m``. "vertical": all along world z. "all": the k-th
    along the k-th point of a Fibonacci sphere (fixed, no RNG).
    """
    if cfg.position_axes not in POSITION_AXES:
        raise NafBenchError(f"fields.naf.position_axes must be one of {', '.join(POSITION_AXES)}, got {cfg.position_axes!r}")
    n = int(cfg.position_frequencies) if cfg.position_axes != "none" else 0
    if n <= 0:
        return torch.zeros(0, 3)
    if not 0 < cfg.wavelength_min_m <= cfg.wavelength_max_m:
        raise NafBenchError("naf needs 0 < wavelength_min_m <= wavelength_max_m")
    lengths = torch.logspace(math.log10(cfg.wavelength_min_m), math.log10(cfg.wavelength_max_m), n, dtype=torch.float64)
    if cfg.position_axes == "vertical":
        dirs = torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64).expand(n, 3)
    else:
        k = torch.arange(n, dtype=torch.float64) + 0.5
        z = 1.0 - 2.0 * k / n
        phi = math.pi * (3.0 - math.sqrt(5.0)) * k
        r = torch.sqrt(1.0 - z * z)
        dirs = torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], dim=1)
    return (dirs * (2.0 * math.pi / lengths)[:, None]).float()


@dataclasses.dataclass
class SceneKeys:
    """A scene prepared for querying: the support, its keys and values, the anchors and their projections."""

    points: torch.Tensor
    """(M, 3) support points (m)."""
    features: torch.Tensor
    """(M, C) their raw features: the values."""
    centre: torch.Tensor
    """(3,) mean of the support points; coordinates are taken relative to it."""
    points_c: torch.Tensor
    """(M, 3) centred support points."""
    points_aug: torch.Tensor
    """(5, M) :func:`augmented_points` of the centred support."""
    token_aug: torch.Tensor
    """(M, D + 1) the query token's first layer applied to every feature, and a column of ones."""
    keys: torch.Tensor
    """(H, M, K) keys of the final attention: content keys, then the relative-position features."""
    anchor_points: torch.Tensor
    """(A, 3) centred anchor points."""
    anchor_kv: list
    """Per block, anchor keys and values (H, A, Dh)."""


class NAFDecoder(nn.Module):
    """D(keys=[X, F], query=[q, f_idw(q)], values=F): cross-attention from query points to the support (module docstring)."""

    def __init__(self, feature_dim: int, cfg: NAFConfig, idw_eps_m2: float, generator: torch.Generator):
        super().__init__()
        if min(cfg.anchor_points, cfg.heads, cfg.model_dim, cfg.key_dim, cfg.token_features) < 1 or cfg.layers < 0:
            raise NafBenchError("naf needs anchor_points, heads, model_dim, key_dim, token_features >= 1 and layers >= 0")
        if cfg.model_dim % cfg.heads:
            raise NafBenchError(f"naf model_dim ({cfg.model_dim}) must be divisible by heads ({cfg.heads})")
        if not 0 < cfg.scale_min_m <= cfg.scale_max_m:
            raise NafBenchError(f"naf needs 0 < scale_min_m <= scale_max_m, got {cfg.scale_min_m}, {cfg.scale_max_m}")
        if cfg.max_sharpness <= 0:
            raise NafBenchError(f"naf needs max_sharpness > 0, got {cfg.max_sharpness}")
        self.feature_dim, self.cfg, self.idw_eps_m2 = feature_dim, cfg, float(idw_eps_m2)
        d, heads = cfg.model_dim, cfg.heads
        self.register_buffer("frequencies", position_frequencies(cfg))
        n_freq = len(self.frequencies)
        t = cfg.token_features
        self.token_in = nn.Linear(feature_dim, t)  # applied to features before interpolation (it is linear)
        self.token_closeness = nn.Linear(1, t, bias=False)
        self.token_mlp = nn.Sequential(nn.GELU(), nn.Linear(t, d), nn.GELU(), nn.Linear(d, d))
        self.key_embed = nn.Sequential(nn.Linear(feature_dim, d), nn.GELU(), nn.Linear(d, d), nn.LayerNorm(d))
        self.blocks = nn.ModuleList([AttentionBlock(d, heads, cfg.ffn_multiplier) for _ in range(cfg.layers)])
        self.final_norm = nn.LayerNorm(d)
        self.final_q = nn.Linear(d, heads * cfg.key_dim, bias=False)
        self.final_k = nn.Linear(d, heads * cfg.key_dim, bias=False)
        self.final_pos = nn.Linear(d, 2 * heads * n_freq, bias=False) if n_freq else None
        self.raw_power = nn.Parameter(torch.full((heads,), _inverse_softplus(1.0)))  # g per head, 1 at the start
        self.final_mix = nn.Linear(d, heads) if heads > 1 else None
        scales = torch.logspace(math.log10(cfg.scale_min_m), math.log10(cfg.scale_max_m), heads)
        self.register_buffer("head_scale2", scales ** 2)
        self.block_gain = nn.Parameter(torch.full((cfg.layers, heads), _inverse_softplus(1.0)))
        _init(self, generator)
        if self.final_mix is not None:
            nn.init.zeros_(self.final_mix.weight)  # ... heads equally mixed ...
        if cfg.neutral_init:  # ... and, by default, no learned similarity yet: the untrained decoder is Eq. 2
            self.zero_similarities()

    @property
    def power(self) -> torch.Tensor:
        """(H,) the distance bias's power g per head (1 is Eq. 2), at most ``max_sharpness``."""
        return nnf.softplus(self.raw_power).clamp_max(self.cfg.max_sharpness)

    def zero_similarities(self) -> None:
        """Zero the query projections of the final attention (content and relative position): only the bias is left."""
        with torch.no_grad():
            self.final_q.weight.zero_()
            if self.final_pos is not None:
                self.final_pos.weight.zero_()

    def constructor_args(self) -> dict:
        return {"feature_dim": self.feature_dim, "cfg": dataclasses.asdict(self.cfg), "idw_eps_m2": self.idw_eps_m2}

    def prepare(self, points: torch.Tensor, features: torch.Tensor, anchors: np.ndarray | None = None) -> SceneKeys:
        """Keys of a support (M, 3) with raw features (M, C); anchors: indices (default a farthest-point subset)."""
        if not self.blocks:
            anchors = np.zeros(0, dtype=np.int64)  # no hidden blocks: no anchors to read
        elif anchors is None:
            anchors = farthest_point_sampling(points.detach().cpu().numpy(), self.cfg.anchor_points)
        anchors = torch.as_tensor(anchors, device=points.device, dtype=torch.long)
        centre = points.detach().mean(0)
        pc = (points - centre).detach()
        tokens = self.key_embed(features)
        heads, m = self.cfg.heads, len(points)
        keys = self.final_k(tokens).reshape(m, heads, self.cfg.key_dim).transpose(0, 1)
        if len(self.frequencies):
            phase = pc @ self.frequencies.T
            keys = torch.cat([keys, torch.cat([phase.cos(), phase.sin()], dim=1).expand(heads, m, -1)], dim=2)
        token_aug = torch.cat([features @ self.token_in.weight.T, torch.ones_like(features[:, :1])], dim=1)
        return SceneKeys(points, features, centre, pc, augmented_points(pc, self.idw_eps_m2), token_aug, keys.contiguous(),
                         pc[anchors], [b.project_anchors(tokens[anchors]) for b in self.blocks])

    def query(self, q: torch.Tensor, keys: SceneKeys, chunk_pairs: int = 1 << 19) -> torch.Tensor:
        """f_D at query points q (Q, 3): (Q, C), differentiable in q (and in the decoder's parameters).

        The (Q, M) passes go in chunks of about ``chunk_pairs / (M heads)``
        queries; the query tokens of ``query_group`` queries at a time (their
        small per-query layers cost per call, not per query).
        """
        chunk = max(1, int(chunk_pairs) // (len(keys.points) * self.cfg.heads))
        group = max(1, -(-max(1, self.cfg.query_group) // chunk)) * chunk
        return torch.cat([self._query_group(q[s:s + group], keys, chunk) for s in range(0, len(q), group)])

    def _query_group(self, q: torch.Tensor, keys: SceneKeys, chunk: int) -> torch.Tensor:
        qc = q - keys.centre
        parts = [DistanceIDW.apply(qc[s:s + chunk], keys.points_aug, keys.points_c, keys.token_aug, self.idw_eps_m2)
                 for s in range(0, len(q), chunk)]
        qv, g, pi = self._token(qc, torch.cat([p[1] for p in parts]), torch.cat([p[2] for p in parts]), keys)
        out = []
        for k, s in enumerate(range(0, len(q), chunk)):
            sl = slice(s, s + chunk)
            out.append(BiasedAttention.apply(parts[k][0], qv[:, sl], keys.keys, g, None if pi is None else pi[:, sl],
                                             keys.features))
        return torch.cat(out)

    def _token(self, qc: torch.Tensor, f_tok: torch.Tensor, log_total: torch.Tensor, keys: SceneKeys):
        """The final attention's query side from centred queries (Q, 3), their token features' IDW (Q, T) and log
        total IDW weight (Q, 1): qv (H, Q, K), g (H,), pi (H, Q) or None."""
        h = self.token_mlp(f_tok + self.token_in.bias + self.token_closeness(log_total / 10.0))
        if self.blocks:
            log_a2 = torch.log(squared_distances(qc, keys.anchor_points)[None] + self.head_scale2[:, None, None])  # (H, Q, A)
            for layer, block in enumerate(self.blocks):
                h = block(h, keys.anchor_kv[layer], -nnf.softplus(self.block_gain[layer])[:, None, None] * log_a2)
        hn = self.final_norm(h)
        heads, n = self.cfg.heads, len(qc)
        qv = self.final_q(hn).reshape(n, heads, self.cfg.key_dim).transpose(0, 1) / math.sqrt(self.cfg.key_dim)
        if self.final_pos is not None:
            nf = len(self.frequencies)
            ab = self.final_pos(hn).reshape(n, heads, 2, nf).permute(2, 1, 0, 3)  # (2, H, Q, P)
            phase = qc @ self.frequencies.T
            c, s = phase.cos(), phase.sin()
            qv = torch.cat([qv, ab[0] * c - ab[1] * s, ab[0] * s + ab[1] * c], dim=2)  # alpha cos(w.(x-q)) + beta sin(w.(x-q))
        g = self.power
        pi = torch.softmax(self.final_mix(hn), dim=1).T.contiguous() if self.final_mix is not None else None
        return qv.contiguous(), g, pi

    def attention_weights(self, q: torch.Tensor, keys: SceneKeys, per_head: bool = False) -> torch.Tensor:
        """The weights (Q, M) over the support that make f_D(q) (rows sum to 1); per head (H, Q, M) if asked.

        Computed directly (plain torch, all queries at once): the reference the
        fused autograd functions are checked against.
        """
        qc = q - keys.centre
        ld, f_tok, log_total = DistanceIDW.apply(qc, keys.points_aug, keys.points_c, keys.token_aug, self.idw_eps_m2)
        qv, g, pi = self._token(qc, f_tok, log_total, keys)
        att = torch.softmax(torch.bmm(qv, keys.keys.transpose(1, 2)) - g[:, None, None] * ld[None], dim=-1)
        if per_head:
            return att
        return att[0] if pi is None else (att * pi[:, :, None]).sum(0)

    def forward(self, q: torch.Tensor, points: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """D(X, q, F): features (Q, C) at queries (Q, 3) of a scene with support points (M, 3) and features (M, C)."""
        return self.query(q, self.prepare(points, features))


# ---------------------------------------------------------------- self-supervision


def cyclic_mnn(features: list[torch.Tensor], order: list[int], k: int = 1, chunk_pairs: int = 1 << 22,
               unique: bool = True) -> torch.Tensor:
    """Keypoints corresponding across all scenes: (K, I) indices, column i into scene i's points.

    Scenes are visited in ``order`` (a cycle). Starting from every point of
    the first, each step takes the feature-nearest point (cosine similarity)
    of the next scene. A chain survives only if, for every adjacent pair of
    the cycle (the last and first included), each of the two points is among
    the ``k`` feature-nearest neighbours of the other in its own scene;
    every other chain is rejected. With ``unique``, so is a chain that
    reuses a point of a more similar one. Similarity products are taken in row chunks of about
    ``chunk_pairs`` entries, so whole clouds fit in memory.
    """
    n = len(features)
    if n < 2 or sorted(order) != list(range(n)):
        raise ValueError(f"cyclic_mnn needs >= 2 scenes and a permutation of their indices as order, got {order} for {n}")
    unit = [nnf.normalize(f.float(), dim=1) for f in features]
    chain = [torch.arange(len(unit[order[0]]), device=unit[0].device)]
    for t in range(1, n):
        chain.append(_chunked(lambda rows, b=unit[order[t]]: (rows @ b.T).argmax(1), unit[order[t - 1]][chain[-1]],
                              len(unit[order[t]]), chunk_pairs))
    keep = torch.ones(len(chain[0]), dtype=torch.bool, device=unit[0].device)
    score = torch.zeros(len(chain[0]), device=unit[0].device)
    for t in range(n):
        a, b = order[t], order[(t + 1) % n]
        pa, pb = chain[t], chain[(t + 1) % n]
        keep &= _rank_chunked(unit[a][pa], unit[b], pb, chunk_pairs) < k
        keep &= _rank_chunked(unit[b][pb], unit[a], pa, chunk_pairs) < k
        score += (unit[a][pa] * unit[b][pb]).sum(1)
    out = torch.empty((int(keep.sum()), n), dtype=torch.long, device=unit[0].device)
    for t in range(n):
        out[:, order[t]] = chain[t][keep]
    return _unique_rows(out, score[keep]) if unique else out


def _unique_rows(keypoints: torch.Tensor, score: torch.Tensor) -> torch.Tensor:
    """Keypoints in which no point of any scene takes part twice: of the chains sharing a point, the one most
    similar around its cycle is kept (order otherwise unchanged). With k > 1 several chains can pass through one
    point, and InfoNCE would then be asked to tell a point from itself."""
    kp = keypoints.cpu().numpy()
    rank = np.argsort(-score.cpu().numpy(), kind="stable")
    keep = np.zeros(len(kp), dtype=bool)
    used = [set() for _ in range(kp.shape[1])]
    for r in rank:
        if all(kp[r, c] not in used[c] for c in range(kp.shape[1])):
            keep[r] = True
            for c in range(kp.shape[1]):
                used[c].add(kp[r, c])
    return keypoints[torch.as_tensor(keep, device=keypoints.device)]


def _chunked(fn, rows: torch.Tensor, width: int, chunk_pairs: int) -> torch.Tensor:
    step = max(1, chunk_pairs // max(1, width))
    return torch.cat([fn(rows[s:s + step]) for s in range(0, len(rows), step)]) if len(rows) else fn(rows)


def _rank_chunked(rows: torch.Tensor, others: torch.Tensor, target: torch.Tensor, chunk_pairs: int) -> torch.Tensor:
    """Per row, how many of ``others`` are strictly more similar than its target (row chunks)."""
    step = max(1, chunk_pairs // max(1, len(others)))
    parts = [_rank_of(rows[s:s + step] @ others.T, target[s:s + step]) for s in range(0, len(rows), step)]
    return torch.cat(parts) if parts else torch.zeros(0, dtype=torch.long, device=rows.device)


def _rank_of(sim: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per row, how many entries are strictly more similar than the target column."""
    return (sim > sim.gather(1, target[:, None])).sum(1)


def info_nce_pairs(outputs: list[torch.Tensor], temperature: float) -> torch.Tensor:
    """Paper Eq. 5 over every ordered pair of scenes (i != j): row k of scene i should match row k of scene j.

    The denominator includes the positive (the standard InfoNCE); Eq. 5 as
    printed leaves it out, which makes the loss unbounded below.
    """
    unit = [nnf.normalize(o, dim=1) for o in outputs]
    labels = torch.arange(len(unit[0]), device=unit[0].device)
    terms = [nnf.cross_entropy(unit[i] @ unit[j].T / temperature, labels)
             for i in range(len(unit)) for j in range(len(unit)) if i != j]
    return torch.stack(terms).mean()


def _split_scene(points: np.ndarray, features: np.ndarray, generator: torch.Generator):
    half = torch.rand(len(points), generator=generator).numpy() < 0.5
    return [(points[half], features[half]), (points[~half], features[~half])]


@dataclasses.dataclass
class TrainingSet:
    """Pre-training scenes reduced to their supports, with their cyclic-MNN keypoints split into train and held out."""

    supports: list[tuple[torch.Tensor, torch.Tensor]]
    """Per scene, support points (M_i, 3) and raw features (M_i, C)."""
    order: list[int]
    train: torch.Tensor
    """(K_train, I) keypoint indices into each support."""
    heldout: torch.Tensor
    """(K_held, I) keypoints kept out of training."""

    @property
    def keypoints(self) -> int:
        return int(len(self.train) + len(self.heldout))


def mnn_rank(cfg: NAFConfig, sizes: list[int]) -> int:
    """The k of the cyclic-MNN check: ``mnn_fraction`` of the smallest support, at least 1."""
    return max(1, int(round(cfg.mnn_fraction * min(sizes))))


def training_set(scenes: list[tuple[np.ndarray, np.ndarray]], cfg: NAFConfig, idw: IDWConfig, generator: torch.Generator,
                 device: str = "cpu", what: str = "NAF") -> TrainingSet:
    """Supports (``thinned(points, idw)``), cyclic-MNN keypoints over them, and the held-out split (module docstring)."""
    if not scenes:
        raise NafBenchError(f"{what} pre-training needs at least one scene")
    dims = {f.shape[1] for _, f in scenes}
    if len(dims) != 1:
        raise NafBenchError(f"{what} pre-training scenes disagree on the feature size: {sorted(dims)}")
    if not 0 <= cfg.heldout_fraction < 1:
        raise NafBenchError(f"fields.naf.heldout_fraction must be in [0, 1), got {cfg.heldout_fraction}")
    if len(scenes) == 1:
        scenes = _split_scene(*scenes[0], generator)
    supports = []
    for points, features in scenes:
        sel = thinned(points, idw)
        supports.append((torch.as_tensor(points[sel], dtype=torch.float32, device=device),
                         torch.as_tensor(features[sel], dtype=torch.float32, device=device)))
    order = torch.randperm(len(supports), generator=generator).tolist()
    keypoints = cyclic_mnn([f for _, f in supports], order, mnn_rank(cfg, [len(x) for x, _ in supports]))
    perm = torch.randperm(len(keypoints), generator=generator).to(keypoints.device)
    n_held = int(math.floor(cfg.heldout_fraction * len(keypoints)))
    held, train = keypoints[perm[:n_held]], keypoints[perm[n_held:]]
    if len(train) < 4:
        raise NafBenchError(f"{what} pre-training found only {len(keypoints)} cyclic-MNN keypoints across {len(supports)} scenes "
                            f"({len(train)} for training); use scenes that show the same kind of object, or raise fields.naf.mnn_fraction")
    return TrainingSet(supports, order, train, held)


def jittered_queries(data: TrainingSet, keypoints: torch.Tensor, jitter_m: float, generator: torch.Generator) -> list[torch.Tensor]:
    """Per scene, its points of ``keypoints`` moved by Gaussian offsets of ``jitter_m`` (m)."""
    out = []
    for s, (points, _) in enumerate(data.supports):
        q = points[keypoints[:, s]]
        out.append(q + jitter_m * torch.randn(q.shape, generator=generator).to(q.device))
    return out


def cross_scene_retrieval(fields: list[Callable[[torch.Tensor], torch.Tensor]], queries: list[torch.Tensor]) -> float:
    """Mean over ordered scene pairs (i, j) of how often query k of scene i is most similar (cosine) to query k of scene j."""
    with torch.no_grad():
        unit = [nnf.normalize(f(q), dim=1) for f, q in zip(fields, queries)]
    hits = [((unit[i] @ unit[j].T).argmax(1) == torch.arange(len(unit[i]), device=unit[i].device)).float().mean()
            for i in range(len(unit)) for j in range(len(unit)) if i != j]
    return float(torch.stack(hits).mean())


def idw_fields(data: TrainingSet, eps_m2: float) -> list[Callable[[torch.Tensor], torch.Tensor]]:
    """Plain Eq. 2 over each training support (the reference every learned field is compared with)."""
    return [lambda q, x=x, f=f: idw_interpolate(q, x, f, eps_m2) for x, f in data.supports]


def fit_keypoints(fields: Callable[[], list[Callable[[torch.Tensor], torch.Tensor]]], parameters, data: TrainingSet,
                  cfg: NAFConfig, iterations: int, learning_rate: float, generator: torch.Generator,
                  every: Callable[[int], None] | None = None) -> list[float]:
    """Adam on InfoNCE (Eq. 5) of jittered training keypoints; ``fields()`` gives each scene's field (rebuilt every step).

    ``every(step)``, if given, is called before each step and after the last (for learning curves).
    """
    opt = torch.optim.Adam(parameters, lr=learning_rate)
    losses = []
    for step in range(iterations):
        if every is not None:
            every(step)
        pick = torch.randperm(len(data.train), generator=generator)[: cfg.keypoints_per_step].to(data.train.device)
        queries = jittered_queries(data, data.train[pick], cfg.query_jitter_m, generator)
        loss = info_nce_pairs([f(q) for f, q in zip(fields(), queries)], cfg.temperature)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    if every is not None:
        every(iterations)
    return losses


def decoder_fields(decoder: NAFDecoder, data: TrainingSet, anchors: list[np.ndarray], chunk_pairs: int = 1 << 19):
    """The decoder's field over each training support (keys prepared now, so they follow the current weights)."""
    keys = [decoder.prepare(x, f, a) for (x, f), a in zip(data.supports, anchors)]
    return [lambda q, k=k: decoder.query(q, k, chunk_pairs) for k in keys]


def pretrain(scenes: list[tuple[np.ndarray, np.ndarray]], cfg: NAFConfig, idw: IDWConfig, generator: torch.Generator,
             device: str = "cpu", curve_every: int = 0, curve_sets: list[TrainingSet] | None = None) -> tuple[NAFDecoder, dict]:
    """Train a decoder on scenes given as (points (N, 3), raw features (N, C)); returns it and a training log.

    The log: losses per step, keypoints (all, training, held out), support
    sizes, and the held-out keypoints' cross-scene retrieval for the
    untrained and trained decoder and for IDW on the same support (queries
    ``retrieval_jitter_m`` off the keypoints). With ``curve_every`` > 0 it
    also records that retrieval every so many steps (``curve``), on the
    held-out keypoints and on each of ``curve_sets`` (e.g. held-out scenes).
    """
    start = time.perf_counter()
    data = training_set(scenes, cfg, idw, generator, device)
    decoder = NAFDecoder(data.supports[0][1].shape[1], cfg, idw.eps_m2, generator).to(device)
    anchors = [farthest_point_sampling(x.cpu().numpy(), cfg.anchor_points) if cfg.layers else None for x, _ in data.supports]
    probe = torch.Generator().manual_seed(12345)  # fixed held-out queries, apart from the training stream
    held_q = jittered_queries(data, data.heldout, cfg.retrieval_jitter_m, probe) if len(data.heldout) else None
    sets = [(data, anchors, held_q)] if held_q is not None else []
    for extra in curve_sets or []:
        sets.append((extra, [farthest_point_sampling(x.cpu().numpy(), cfg.anchor_points) if cfg.layers else None
                             for x, _ in extra.supports],
                     jittered_queries(extra, torch.cat([extra.train, extra.heldout]), cfg.retrieval_jitter_m, probe)))

    def retrieval() -> list[float]:
        decoder.eval()
        with torch.no_grad():
            out = [cross_scene_retrieval(decoder_fields(decoder, d, a, idw.chunk_pairs), q) for d, a, q in sets]
        decoder.train()
        return out

    curve = []

    def every(step: int) -> None:
        if curve_every > 0 and (step % curve_every == 0 or step == cfg.iterations):
            curve.append({"step": step, "retrieval": retrieval()})

    before = retrieval()[0] if held_q is not None else None
    decoder.train()
    losses = fit_keypoints(lambda: decoder_fields(decoder, data, anchors, idw.chunk_pairs), decoder.parameters(), data,
                           cfg, cfg.iterations, cfg.learning_rate, generator, every if curve_every > 0 else None)
    decoder.eval()
    log = {"losses": losses, "keypoints": data.keypoints, "train_keypoints": int(len(data.train)),
           "heldout_keypoints": int(len(data.heldout)), "scenes": len(data.supports), "order": data.order,
           "support_points": [int(len(x)) for x, _ in data.supports]}
    if held_q is not None:
        log["heldout_retrieval"] = {"decoder": retrieval()[0], "untrained": before,
                                    "idw": cross_scene_retrieval(idw_fields(data, idw.eps_m2), held_q),
                                    "jitter_m": cfg.retrieval_jitter_m, "chance": 1.0 / len(data.heldout)}
    if curve:
        log["curve"] = curve
    log["seconds"] = time.perf_counter() - start
    return decoder, log


def keypoint_retrieval_accuracy(field_a, field_b, points_a: torch.Tensor, points_b: torch.Tensor) -> float:
    """Fraction of keypoints k whose field feature at points_a[k] is most similar (cosine) to that at points_b[k] among all points_b.

    ``field_a`` and ``field_b`` map (Q, 3) to (Q, C); chance is 1 / K.
    """
    with torch.no_grad():
        fa = nnf.normalize(field_a(points_a), dim=1)
        fb = nnf.normalize(field_b(points_b), dim=1)
        return float(((fa @ fb.T).argmax(1) == torch.arange(len(fa), device=fa.device)).float().mean())


class NAFField(FeatureField):
    """A frozen decoder over one scene's support: queries (Q, 3) -> f_D (Q, C). Any decoder with ``prepare``,
    ``query``, ``attention_weights`` and ``feature_dim`` (this module's, or the ``naf_idw_residual`` control's)."""

    def __init__(self, decoder: nn.Module, points: np.ndarray, features: np.ndarray, chunk_pairs: int, device: str = "cpu"):
        self.device = torch.device(device)
        self.decoder = decoder.to(self.device).eval().requires_grad_(False)
        self.chunk_pairs = chunk_pairs
        self.support_points = np.asarray(points, dtype=np.float32)
        with torch.no_grad():
            self.keys = self.decoder.prepare(torch.as_tensor(self.support_points, device=self.device),
                                             torch.as_tensor(np.asarray(features, dtype=np.float32), device=self.device))
        self.dim = decoder.feature_dim

    def query(self, points: torch.Tensor) -> torch.Tensor:
        return self.decoder.query(points, self.keys, self.chunk_pairs)

    def weights(self, points: torch.Tensor) -> torch.Tensor:
        """(Q, M) attention weights over ``support_points`` at query points (Q, 3) (rows sum to 1)."""
        with torch.no_grad():
            return self.decoder.attention_weights(points.to(self.device, torch.float32), self.keys)

    attention_weights = weights


@FIELDS.register
class NAFKind(FieldKind):
    name = "naf"
    description = ("Neural Attention Field: cross-attention from query points to the scene's support points, keys [X, F] with "
                   "relative positions, values F, distance bias; trained self-supervised (cyclic MNN + InfoNCE).")
    needs_pretraining = True

    def training_arrays(self, scene: SceneFeatures) -> list[np.ndarray]:
        return [scene.points, scene.fused_features]

    def hashed_config(self, cfg: FieldsConfig) -> object:
        return {"naf": dataclasses.asdict(cfg.naf), "idw_eps_m2": cfg.idw.eps_m2,
                "max_support_points": cfg.idw.max_support_points}

    def model_from(self, constructor: dict) -> torch.nn.Module:
        return NAFDecoder(constructor["feature_dim"], NAFConfig(**constructor["cfg"]), constructor["idw_eps_m2"],
                          torch.Generator().manual_seed(0))

    def pretrain(self, scenes: list[SceneFeatures], cfg: FieldsConfig, generator: torch.Generator,
                 device: str = "cpu") -> Pretrained:
        decoder, log = pretrain([(s.points, s.fused_features) for s in scenes], cfg.naf, cfg.idw, generator, device)
        return Pretrained(self.name, decoder, log)

    def build(self, scene: SceneFeatures, cfg: FieldsConfig, pretrained: Pretrained | None = None,
              device: str = "cpu") -> FeatureField:
        if pretrained is None or not isinstance(pretrained.model, NAFDecoder):
            raise NafBenchError("the naf field needs its trained decoder: pass FIELDS.get('naf').load_or_pretrain(...)")
        decoder = pretrained.model
        if decoder.feature_dim != scene.dim:
            raise NafBenchError(f"naf decoder was trained on {decoder.feature_dim}-channel features, the scene has {scene.dim}")
        keep = thinned(scene.points, cfg.idw)  # the same support as dff and sparsedff
        return NAFField(decoder, scene.points[keep], scene.fused_features[keep], cfg.idw.chunk_pairs, device)
