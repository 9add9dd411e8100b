"""The Neural Attention Field (paper Sec. 3.2-3.3): a light transformer decoder and its self-supervised training.

Decoder ``D(keys=[X, F], query=[q, f_idw(q)], values=F)``
----------------------------------------------------------
- The scene is summarised by ``key_points`` points X (farthest-point
  sampled) with their raw features F, and a coarser ``anchor_points`` subset
  of them. A query point q becomes a token from ``f_idw(q)`` (Eq. 2 over X)
  and the log of its total IDW weight (how close it is to the cloud).
- Every attention logit carries a distance bias (the appendix: pairwise
  distances weight the keys and queries), ``-g * log(d^2 + l^2)``: a learned
  power g of an inverse-distance weight, with a length scale l per head.
- ``layers`` cross-attention blocks (pre-norm, feed-forward) let the query
  token read the whole scene through the anchors (which object am I near,
  what surrounds me), with head length scales from ``scale_min_m`` to
  ``scale_max_m``.
- A final attention over all key points gives the weights that *replace*
  the IDW weights of Eq. 2: ``f_D(q) = sum_j a_j F_j`` with
  ``a_j ~ exp(s_j) / (|q - x_j|^2 + eps)^g``: s_j is the learned query-key
  similarity (unit keys, query vector capped so ``|s_j| <= max_similarity``)
  and g a learned per-query sharpness. Both start neutral (zero query
  projection, g = 1), so an untrained decoder *is* Eq. 2 over the key points
  and training moves it from there. The field is smooth in q (no neighbour
  search, no cut-offs).
- Positions enter only through distances unless ``use_coordinates`` is set:
  the field is unchanged when the scene is moved rigidly, which is what
  transfer between scenes with objects in new poses needs.

Training (no demos)
-------------------
Cyclic mutual-nearest-neighbour keypoints (:func:`cyclic_mnn`) are found
across the pre-training scenes from the raw features; then in each step the
decoder is queried at a batch of them (jittered by ``query_jitter_m`` so the
near-surface space is learned too) in every scene, and InfoNCE (Eq. 5) keeps
keypoint k of scene i closest to keypoint k of every other scene j. With a
single scene, its cloud is split at random into two halves that play two
scenes.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import nn

from naf_bench.errors import NafBenchError
from naf_bench.features.backproject import SceneFeatures
from naf_bench.fields.base import FeatureField, FieldKind, Pretrained
from naf_bench.fields.config import FieldsConfig, IDWConfig, NAFConfig
from naf_bench.fields.idw import farthest_point_sampling
from naf_bench.fields.registry import FIELDS

MAX_SHARPNESS = 4.0
"""Largest power of the inverse-distance weight the final attention may learn (1 is Eq. 2)."""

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


@dataclasses.dataclass
class SceneKeys:
    """A scene prepared for querying: key points and features, anchor points, and tokens and projections of both."""

    points: torch.Tensor
    """(M, 3) key points (m)."""
    features: torch.Tensor
    """(M, C) their raw features: the values."""
    centre: torch.Tensor
    """(3,) mean of the key points; coordinates are taken relative to it (accuracy of the distance product)."""
    points_aug: torch.Tensor
    """(5, M) centred key points arranged so that [q, |q|^2, 1] @ points_aug = |q - x|^2 (+ nothing)."""
    features_aug: torch.Tensor
    """(M, C + 1) features with a column of ones (weighted sums and weight totals in one product)."""
    final_keys: torch.Tensor
    """(M, D) unit keys of the final attention."""
    anchor_points: torch.Tensor
    """(A, 3) anchor points (m)."""
    anchor_kv: list
    """Per block, anchor keys and values (H, A, Dh)."""


class NAFDecoder(nn.Module):
    """D(keys=[X, F], query=[q, f_idw(q)], values=F): attention weights over the scene's key points replace IDW weights."""

    def __init__(self, feature_dim: int, cfg: NAFConfig, idw_eps_m2: float, generator: torch.Generator):
        super().__init__()
        if cfg.key_points < 2 or cfg.anchor_points < 1 or cfg.layers < 0 or cfg.heads < 1 or cfg.model_dim < 1:
            raise NafBenchError("naf needs key_points >= 2, anchor_points >= 1, layers >= 0, heads >= 1, model_dim >= 1")
        if not 0 < cfg.scale_min_m <= cfg.scale_max_m:
            raise NafBenchError(f"naf needs 0 < scale_min_m <= scale_max_m, got {cfg.scale_min_m}, {cfg.scale_max_m}")
        self.feature_dim, self.cfg, self.idw_eps_m2 = feature_dim, cfg, float(idw_eps_m2)
        d = cfg.model_dim
        extra = 3 if cfg.use_coordinates else 0
        self.query_embed = nn.Sequential(nn.Linear(feature_dim + 1 + extra, d), nn.GELU(), nn.Linear(d, d))
        self.key_embed = nn.Sequential(nn.Linear(feature_dim + extra, d), nn.GELU(), nn.Linear(d, d), nn.LayerNorm(d))
        self.blocks = nn.ModuleList([AttentionBlock(d, cfg.heads, cfg.ffn_multiplier) for _ in range(cfg.layers)])
        self.final_norm = nn.LayerNorm(d)
        self.final_q = nn.Linear(d, d, bias=False)
        self.final_k = nn.Linear(d, d, bias=False)
        self.final_gain = nn.Linear(d, 1)
        scales = torch.logspace(math.log10(cfg.scale_min_m), math.log10(cfg.scale_max_m), cfg.heads)
        self.register_buffer("head_scale2", scales ** 2)
        self.block_gain = nn.Parameter(torch.full((cfg.layers, cfg.heads), _inverse_softplus(1.0)))
        _init(self, generator)
        nn.init.zeros_(self.final_q.weight)  # start as inverse-distance weighting: s = 0 ...
        nn.init.zeros_(self.final_gain.weight)  # ... and sharpness 1
        nn.init.constant_(self.final_gain.bias, _inverse_softplus(1.0))

    def constructor_args(self) -> dict:
        return {"feature_dim": self.feature_dim, "cfg": dataclasses.asdict(self.cfg), "idw_eps_m2": self.idw_eps_m2}

    def prepare(self, points: torch.Tensor, features: torch.Tensor) -> SceneKeys:
        """Tokens of a scene's key points (M, 3) with raw features (M, C); anchors are a farthest-point subset."""
        inputs = torch.cat([features, points], dim=1) if self.cfg.use_coordinates else features
        tokens = self.key_embed(inputs)
        anchors = torch.as_tensor(farthest_point_sampling(points.detach().cpu().numpy(), self.cfg.anchor_points),
                                  device=points.device)
        centre = points.detach().mean(0)
        pc = points - centre
        points_aug = torch.cat([-2.0 * pc, torch.ones_like(pc[:, :1]), (pc * pc).sum(1, keepdim=True)], dim=1).T
        features_aug = torch.cat([features, torch.ones_like(features[:, :1])], dim=1)
        return SceneKeys(points, features, centre, points_aug, features_aug, nnf.normalize(self.final_k(tokens), dim=1),
                         points[anchors], [b.project_anchors(tokens[anchors]) for b in self.blocks])

    def query(self, q: torch.Tensor, keys: SceneKeys, chunk_pairs: int = 1 << 19) -> torch.Tensor:
        """f_D at query points q (Q, 3): (Q, C), differentiable in q (and in the decoder's parameters).

        Queries go through in chunks of about ``chunk_pairs / M`` so the
        (chunk, M) attention matrices bound the memory.
        """
        chunk = max(1, int(chunk_pairs) // len(keys.points))
        return torch.cat([self._query_chunk(q[s:s + chunk], keys) for s in range(0, len(q), chunk)])

    def _query_chunk(self, q: torch.Tensor, keys: SceneKeys) -> torch.Tensor:
        # Every (Q, M) operation below is one pass over memory: the distances come out of one matrix
        # product, the feature sums and the weight sums out of another.
        qc = q - keys.centre
        q_aug = torch.cat([qc, (qc * qc).sum(1, keepdim=True), torch.ones_like(qc[:, :1])], dim=1)
        log_d2 = torch.log((q_aug @ keys.points_aug).clamp_min(self.idw_eps_m2))  # log(d^2 + eps)
        fw = torch.exp(-log_d2) @ keys.features_aug  # Eq. 2: weights 1 / (d^2 + eps), then their sum
        f_idw = fw[:, :-1] / fw[:, -1:]
        log_total = torch.log(fw[:, -1:])  # how close the query is to the cloud (about -log d^2 of its nearest points)
        h = self.query_embed(torch.cat([f_idw, log_total / 10.0] + ([q] if self.cfg.use_coordinates else []), dim=1))
        if self.blocks:
            log_a2 = torch.log(squared_distances(q, keys.anchor_points)[None] + self.head_scale2[:, None, None])  # (H, Q, A)
            for layer, block in enumerate(self.blocks):
                h = block(h, keys.anchor_kv[layer], -nnf.softplus(self.block_gain[layer])[:, None, None] * log_a2)
        # The learned weights replacing Eq. 2's: a_j ~ exp(s_j) / (d_j^2 + eps)^g, with a per-query sharpness g
        # (1 at the start) and similarities s_j of unit keys and a query vector capped at length max_similarity.
        # log_total >= -log(d_j^2 + eps) for every j, so subtracting it keeps exp() bounded by exp(max_similarity).
        hn = self.final_norm(h)
        gain = nnf.softplus(self.final_gain(hn)).clamp_max(MAX_SHARPNESS)  # (Q, 1)
        bound = self.cfg.max_similarity
        if bound > 0:
            v = self.final_q(hn)
            s = (v * (bound / v.norm(dim=1, keepdim=True).clamp_min(bound))) @ keys.final_keys.T
            logits = torch.addcmul(s, gain, log_d2 + log_total, value=-1.0)
        else:
            logits = -gain * (log_d2 + log_total)
        aw = torch.exp(logits) @ keys.features_aug
        return aw[:, :-1] / aw[:, -1:]

    def forward(self, q: torch.Tensor, points: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """D(X, q, F): features (Q, C) at queries (Q, 3) of a scene with key points (M, 3) and features (M, C)."""
        return self.query(q, self.prepare(points, features))


def key_subset(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of the decoder's key points: farthest-point sample of ``count`` (order-independent)."""
    return farthest_point_sampling(points, count)


def cyclic_mnn(features: list[torch.Tensor], order: list[int], k: int = 1) -> torch.Tensor:
    """Keypoints corresponding across all scenes: (K, I) indices, column i into scene i's points.

    Scenes are visited in ``order`` (a cycle). Starting from every point of
    the first, each step takes the feature-nearest point (cosine similarity)
    of the next scene. A chain survives only if, for every adjacent pair of
    the cycle (the last and first included), each of the two points is among
    the ``k`` feature-nearest neighbours of the other in its own scene;
    every other chain is rejected.
    """
    n = len(features)
    if n < 2 or sorted(order) != list(range(n)):
        raise ValueError(f"cyclic_mnn needs >= 2 scenes and a permutation of their indices as order, got {order} for {n}")
    unit = [nnf.normalize(f.float(), dim=1) for f in features]
    chain = [torch.arange(len(unit[order[0]]), device=unit[0].device)]
    for t in range(1, n):
        chain.append((unit[order[t - 1]][chain[-1]] @ unit[order[t]].T).argmax(1))
    keep = torch.ones(len(chain[0]), dtype=torch.bool, device=unit[0].device)
    for t in range(n):
        a, b = order[t], order[(t + 1) % n]
        pa, pb = chain[t], chain[(t + 1) % n]
        keep &= _rank_of(unit[a][pa] @ unit[b].T, pb) < k
        keep &= _rank_of(unit[b][pb] @ unit[a].T, pa) < k
    out = torch.empty((int(keep.sum()), n), dtype=torch.long, device=unit[0].device)
    for t in range(n):
        out[:, order[t]] = chain[t][keep]
    return out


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


def pretrain(scenes: list[tuple[np.ndarray, np.ndarray]], cfg: NAFConfig, idw: IDWConfig, generator: torch.Generator,
             device: str = "cpu") -> tuple[NAFDecoder, dict]:
    """Train a decoder on scenes given as (points (N, 3), raw features (N, C)); returns it and a training log.

    Adam for ``cfg.iterations`` steps on the InfoNCE self-consistency loss
    of cyclic-MNN keypoints (module docstring).
    """
    if not scenes:
        raise NafBenchError("NAF pre-training needs at least one scene")
    dims = {f.shape[1] for _, f in scenes}
    if len(dims) != 1:
        raise NafBenchError(f"NAF pre-training scenes disagree on the feature size: {sorted(dims)}")
    start = time.perf_counter()
    if len(scenes) == 1:
        scenes = _split_scene(*scenes[0], generator)
    keys = []
    for points, features in scenes:
        sel = key_subset(points, cfg.key_points)
        keys.append((torch.as_tensor(points[sel], dtype=torch.float32, device=device),
                     torch.as_tensor(features[sel], dtype=torch.float32, device=device)))
    order = torch.randperm(len(keys), generator=generator).tolist()
    keypoints = cyclic_mnn([f for _, f in keys], order, cfg.mnn_k)
    if len(keypoints) < 4:
        raise NafBenchError(f"NAF pre-training found only {len(keypoints)} cyclic-MNN keypoints across {len(keys)} scenes; "
                            "use scenes that show the same kind of object, or raise fields.naf.mnn_k")
    decoder = NAFDecoder(dims.pop(), cfg, idw.eps_m2, generator).to(device)
    opt = torch.optim.Adam(decoder.parameters(), lr=cfg.learning_rate)
    losses = []
    for _ in range(cfg.iterations):
        pick = torch.randperm(len(keypoints), generator=generator)[: cfg.keypoints_per_step].to(device)
        outputs = []
        for s, (points, features) in enumerate(keys):
            q = points[keypoints[pick, s]]
            q = q + cfg.query_jitter_m * torch.randn(q.shape, generator=generator).to(device)
            outputs.append(decoder(q, points, features))
        loss = info_nce_pairs(outputs, cfg.temperature)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    decoder.eval()
    log = {"losses": losses, "keypoints": int(len(keypoints)), "scenes": len(keys), "order": order,
           "seconds": time.perf_counter() - start}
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
    """A frozen decoder over one scene's key points: queries (Q, 3) -> f_D (Q, C)."""

    def __init__(self, decoder: NAFDecoder, points: np.ndarray, features: np.ndarray, chunk_pairs: int, device: str = "cpu"):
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


@FIELDS.register
class NAFKind(FieldKind):
    name = "naf"
    description = "Neural Attention Field: a distance-biased transformer decoder over multi-view point features, trained self-supervised (cyclic MNN + InfoNCE)."
    needs_pretraining = True

    def training_arrays(self, scene: SceneFeatures) -> list[np.ndarray]:
        return [scene.points, scene.fused_features]

    def hashed_config(self, cfg: FieldsConfig) -> object:
        import dataclasses

        return {"naf": dataclasses.asdict(cfg.naf), "idw_eps_m2": cfg.idw.eps_m2}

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
        keep = key_subset(scene.points, decoder.cfg.key_points)
        return NAFField(decoder, scene.points[keep], scene.fused_features[keep], cfg.idw.chunk_pairs, device)
