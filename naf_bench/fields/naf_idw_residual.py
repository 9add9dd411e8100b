"""``naf_idw_residual``: the first NAF decoder, kept as a control beside the paper's decoder (:mod:`naf_bench.fields.naf`).

Its final attention is inverse-distance weighting times a learned factor:
``a_j ~ exp(s_j) / (|q - x_j|^2 + eps)^g`` over ``key_points`` (512)
farthest points of the scene, with ``|s_j| <= max_similarity`` (2), a
zero-initialised query projection (so the untrained decoder *is* Eq. 2 over
its key points) and a learned per-query power g. Keys come from the
features only (``use_coordinates`` off), and its cyclic-MNN keypoints are
found among the 512 key points. Measured on the monkey scenes it stays
close to IDW (output cosine about 0.97 with it) and most of what it gains
is the learned power g: the ``dff_sharp`` control isolates that part, and
this one isolates "IDW plus a bounded learned re-weighting". Behaviour is
exactly that of the decoder the project shipped first; only names moved.

Decoder ``D(keys=[X, F], query=[q, f_idw(q)], values=F)``
----------------------------------------------------------
- The scene is summarised by ``key_points`` points X (farthest-point
  sampled) with their raw features F, and a coarser ``anchor_points`` subset
  of them. A query point q becomes a token from ``f_idw(q)`` (Eq. 2 over X)
  and the log of its total IDW weight (how close it is to the cloud).
- ``layers`` distance-biased cross-attention blocks over the anchors refine
  the query token (:class:`naf_bench.fields.naf.AttentionBlock`).
- The final attention over all key points replaces the IDW weights of
  Eq. 2 as above. Positions enter only through distances unless
  ``use_coordinates`` is set, so the field is unchanged when the scene is
  moved rigidly.

Training: cyclic-MNN keypoints among the key points of the pre-training
scenes, InfoNCE (Eq. 5) on the decoder outputs at jittered keypoints.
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
from naf_bench.fields.config import FieldsConfig, IDWConfig, NAFIDWResidualConfig
from naf_bench.fields.idw import farthest_point_sampling
from naf_bench.fields import naf as core  # used at run time only (naf imports the registry, which imports this)
from naf_bench.fields.registry import FIELDS

MAX_SHARPNESS = 4.0
"""Largest power of the inverse-distance weight the final attention may learn (1 is Eq. 2)."""


@dataclasses.dataclass
class ResidualSceneKeys:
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


class IDWResidualDecoder(nn.Module):
    """D(keys=[X, F], query=[q, f_idw(q)], values=F): attention weights over the scene's key points replace IDW weights."""

    def __init__(self, feature_dim: int, cfg: NAFIDWResidualConfig, idw_eps_m2: float, generator: torch.Generator):
        super().__init__()
        if cfg.key_points < 2 or cfg.anchor_points < 1 or cfg.layers < 0 or cfg.heads < 1 or cfg.model_dim < 1:
            raise NafBenchError("naf_idw_residual needs key_points >= 2, anchor_points >= 1, layers >= 0, heads >= 1, model_dim >= 1")
        if not 0 < cfg.scale_min_m <= cfg.scale_max_m:
            raise NafBenchError(f"naf_idw_residual needs 0 < scale_min_m <= scale_max_m, got {cfg.scale_min_m}, {cfg.scale_max_m}")
        self.feature_dim, self.cfg, self.idw_eps_m2 = feature_dim, cfg, float(idw_eps_m2)
        d = cfg.model_dim
        extra = 3 if cfg.use_coordinates else 0
        self.query_embed = nn.Sequential(nn.Linear(feature_dim + 1 + extra, d), nn.GELU(), nn.Linear(d, d))
        self.key_embed = nn.Sequential(nn.Linear(feature_dim + extra, d), nn.GELU(), nn.Linear(d, d), nn.LayerNorm(d))
        self.blocks = nn.ModuleList([core.AttentionBlock(d, cfg.heads, cfg.ffn_multiplier) for _ in range(cfg.layers)])
        self.final_norm = nn.LayerNorm(d)
        self.final_q = nn.Linear(d, d, bias=False)
        self.final_k = nn.Linear(d, d, bias=False)
        self.final_gain = nn.Linear(d, 1)
        scales = torch.logspace(math.log10(cfg.scale_min_m), math.log10(cfg.scale_max_m), cfg.heads)
        self.register_buffer("head_scale2", scales ** 2)
        self.block_gain = nn.Parameter(torch.full((cfg.layers, cfg.heads), core._inverse_softplus(1.0)))
        core._init(self, generator)
        nn.init.zeros_(self.final_q.weight)  # start as inverse-distance weighting: s = 0 ...
        nn.init.zeros_(self.final_gain.weight)  # ... and sharpness 1
        nn.init.constant_(self.final_gain.bias, core._inverse_softplus(1.0))

    def constructor_args(self) -> dict:
        return {"feature_dim": self.feature_dim, "cfg": dataclasses.asdict(self.cfg), "idw_eps_m2": self.idw_eps_m2}

    def prepare(self, points: torch.Tensor, features: torch.Tensor) -> ResidualSceneKeys:
        """Tokens of a scene's key points (M, 3) with raw features (M, C); anchors are a farthest-point subset."""
        inputs = torch.cat([features, points], dim=1) if self.cfg.use_coordinates else features
        tokens = self.key_embed(inputs)
        anchors = torch.as_tensor(farthest_point_sampling(points.detach().cpu().numpy(), self.cfg.anchor_points),
                                  device=points.device)
        centre = points.detach().mean(0)
        pc = points - centre
        points_aug = torch.cat([-2.0 * pc, torch.ones_like(pc[:, :1]), (pc * pc).sum(1, keepdim=True)], dim=1).T
        features_aug = torch.cat([features, torch.ones_like(features[:, :1])], dim=1)
        return ResidualSceneKeys(points, features, centre, points_aug, features_aug, nnf.normalize(self.final_k(tokens), dim=1),
                         points[anchors], [b.project_anchors(tokens[anchors]) for b in self.blocks])

    def query(self, q: torch.Tensor, keys: ResidualSceneKeys, chunk_pairs: int = 1 << 19) -> torch.Tensor:
        """f_D at query points q (Q, 3): (Q, C), differentiable in q (and in the decoder's parameters).

        Queries go through in chunks of about ``chunk_pairs / M`` so the
        (chunk, M) attention matrices bound the memory.
        """
        chunk = max(1, int(chunk_pairs) // len(keys.points))
        return torch.cat([self._query_chunk(q[s:s + chunk], keys) for s in range(0, len(q), chunk)])

    def _query_chunk(self, q: torch.Tensor, keys: ResidualSceneKeys) -> torch.Tensor:
        aw = torch.exp(self._logits(q, keys)) @ keys.features_aug
        return aw[:, :-1] / aw[:, -1:]

    def attention_weights(self, q: torch.Tensor, keys: ResidualSceneKeys) -> torch.Tensor:
        """(Q, M) the weights over the key points that make the field at q (Q, 3); rows sum to 1."""
        return torch.softmax(self._logits(q, keys), dim=1)

    def _logits(self, q: torch.Tensor, keys: ResidualSceneKeys) -> torch.Tensor:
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
            log_a2 = torch.log(core.squared_distances(q, keys.anchor_points)[None] + self.head_scale2[:, None, None])  # (H, Q, A)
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
        return logits

    def forward(self, q: torch.Tensor, points: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """D(X, q, F): features (Q, C) at queries (Q, 3) of a scene with key points (M, 3) and features (M, C)."""
        return self.query(q, self.prepare(points, features))


def key_subset(points: np.ndarray, count: int) -> np.ndarray:
    """Indices of the decoder's key points: farthest-point sample of ``count`` (order-independent)."""
    return farthest_point_sampling(points, count)


def pretrain(scenes: list[tuple[np.ndarray, np.ndarray]], cfg: NAFIDWResidualConfig, idw: IDWConfig, generator: torch.Generator,
             device: str = "cpu") -> tuple[IDWResidualDecoder, dict]:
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
        scenes = core._split_scene(*scenes[0], generator)
    keys = []
    for points, features in scenes:
        sel = key_subset(points, cfg.key_points)
        keys.append((torch.as_tensor(points[sel], dtype=torch.float32, device=device),
                     torch.as_tensor(features[sel], dtype=torch.float32, device=device)))
    order = torch.randperm(len(keys), generator=generator).tolist()
    keypoints = core.cyclic_mnn([f for _, f in keys], order, cfg.mnn_k, unique=False)  # as first shipped: chains may share points
    if len(keypoints) < 4:
        raise NafBenchError(f"NAF pre-training found only {len(keypoints)} cyclic-MNN keypoints across {len(keys)} scenes; "
                            "use scenes that show the same kind of object, or raise fields.naf_idw_residual.mnn_k")
    decoder = IDWResidualDecoder(dims.pop(), cfg, idw.eps_m2, generator).to(device)
    opt = torch.optim.Adam(decoder.parameters(), lr=cfg.learning_rate)
    losses = []
    for _ in range(cfg.iterations):
        pick = torch.randperm(len(keypoints), generator=generator)[: cfg.keypoints_per_step].to(device)
        outputs = []
        for s, (points, features) in enumerate(keys):
            q = points[keypoints[pick, s]]
            q = q + cfg.query_jitter_m * torch.randn(q.shape, generator=generator).to(device)
            outputs.append(decoder(q, points, features))
        loss = core.info_nce_pairs(outputs, cfg.temperature)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    decoder.eval()
    log = {"losses": losses, "keypoints": int(len(keypoints)), "scenes": len(keys), "order": order,
           "seconds": time.perf_counter() - start}
    return decoder, log


@FIELDS.register
class NAFIDWResidualKind(FieldKind):
    name = "naf_idw_residual"
    description = "Control: the first NAF decoder, IDW weights over 512 key points times a bounded learned factor exp(s), trained like NAF."
    needs_pretraining = True

    def training_arrays(self, scene: SceneFeatures) -> list[np.ndarray]:
        return [scene.points, scene.fused_features]

    def hashed_config(self, cfg: FieldsConfig) -> object:
        return {"naf_idw_residual": dataclasses.asdict(cfg.naf_idw_residual), "idw_eps_m2": cfg.idw.eps_m2}

    def model_from(self, constructor: dict) -> torch.nn.Module:
        return IDWResidualDecoder(constructor["feature_dim"], NAFIDWResidualConfig(**constructor["cfg"]),
                                  constructor["idw_eps_m2"], torch.Generator().manual_seed(0))

    def pretrain(self, scenes: list[SceneFeatures], cfg: FieldsConfig, generator: torch.Generator,
                 device: str = "cpu") -> Pretrained:
        decoder, log = pretrain([(s.points, s.fused_features) for s in scenes], cfg.naf_idw_residual, cfg.idw, generator, device)
        return Pretrained(self.name, decoder, log)

    def build(self, scene: SceneFeatures, cfg: FieldsConfig, pretrained: Pretrained | None = None,
              device: str = "cpu") -> FeatureField:
        if pretrained is None or not isinstance(pretrained.model, IDWResidualDecoder):
            raise NafBenchError("the naf_idw_residual field needs its trained decoder: pass FIELDS.get('naf_idw_residual').load_or_pretrain(...)")
        decoder = pretrained.model
        if decoder.feature_dim != scene.dim:
            raise NafBenchError(f"naf_idw_residual decoder was trained on {decoder.feature_dim}-channel features, the scene has {scene.dim}")
        keep = key_subset(scene.points, decoder.cfg.key_points)
        return core.NAFField(decoder, scene.points[keep], scene.fused_features[keep], cfg.idw.chunk_pairs, device)
