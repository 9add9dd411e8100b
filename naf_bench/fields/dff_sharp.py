"""``dff_sharp`` (a control): DFF's inverse-distance weighting with a sharpened, learned power and no attention.

``f(q) = sum_j w_j^p f_j / sum_j w_j^p`` with ``w_j = 1 / (|q - x_j|^2 + eps)``
over the same support as every other field (``thinned(points, fields.idw)``).
The single scalar p (1 is Eq. 2) is learned by exactly NAF's self-supervised
objective (cyclic-MNN keypoints on the supports, InfoNCE of the field at
jittered keypoints; ``fields.naf`` gives the keypoint settings,
``fields.dff_sharp`` the steps and learning rate), and cached like the other
pre-trained kinds. It answers whether NAF's gain over DFF is attention or
merely a sharper kernel: NAF's attention with its learned similarities
zeroed is this field with a per-query power.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
import torch.nn.functional as nnf
from torch import nn

from naf_bench.errors import NafBenchError
from naf_bench.features.backproject import SceneFeatures
from naf_bench.fields.base import FeatureField, FieldKind, Pretrained
from naf_bench.fields.config import DFFSharpConfig, FieldsConfig, IDWConfig, NAFConfig
from naf_bench.fields.idw import thinned
from naf_bench.fields import naf as core  # used at run time only (naf imports the registry, which imports this)
from naf_bench.fields.registry import FIELDS


class SharpIDW(nn.Module):
    """Weights ``(|q - x|^2 + eps)^-p`` with one learned power p = softplus(raw) (start ``initial_power``)."""

    def __init__(self, initial_power: float, idw_eps_m2: float):
        super().__init__()
        if initial_power <= 0:
            raise NafBenchError(f"fields.dff_sharp.initial_power must be > 0, got {initial_power}")
        self.initial_power, self.idw_eps_m2 = float(initial_power), float(idw_eps_m2)
        self.raw_power = nn.Parameter(torch.tensor(math.log(math.expm1(self.initial_power))))

    @property
    def power(self) -> torch.Tensor:
        return nnf.softplus(self.raw_power)

    def constructor_args(self) -> dict:
        return {"initial_power": self.initial_power, "idw_eps_m2": self.idw_eps_m2}

    def prepare(self, points: torch.Tensor, features: torch.Tensor) -> tuple:
        centre = points.detach().mean(0)
        pc = (points - centre).detach()
        return centre, pc, core.augmented_points(pc, self.idw_eps_m2), torch.ones_like(features[:, :1]), features

    def query(self, q: torch.Tensor, prepared: tuple, chunk_pairs: int = 1 << 19) -> torch.Tensor:
        """Features (Q, C) at queries (Q, 3), in chunks of about ``chunk_pairs / M``; differentiable in q and p."""
        centre, pc, aug, ones, features = prepared
        chunk = max(1, int(chunk_pairs) // len(pc))
        out = []
        for s in range(0, len(q), chunk):
            qc = q[s:s + chunk] - centre
            ld, _, _ = core.DistanceIDW.apply(qc, aug, pc, ones, self.idw_eps_m2)
            out.append(core.BiasedAttention.apply(ld, None, None, self.power.reshape(1), None, features))
        return torch.cat(out)


def pretrain(scenes: list[tuple[np.ndarray, np.ndarray]], cfg: DFFSharpConfig, objective: NAFConfig, idw: IDWConfig,
             generator: torch.Generator, device: str = "cpu") -> tuple[SharpIDW, dict]:
    """Learn p on scenes (points (N, 3), raw features (N, C)) with NAF's objective; the model and a training log."""
    start = time.perf_counter()
    data = core.training_set(scenes, objective, idw, generator, device, what="dff_sharp")
    model = SharpIDW(cfg.initial_power, idw.eps_m2).to(device)
    prepared = [model.prepare(x, f) for x, f in data.supports]
    fields = [lambda q, p=p: model.query(q, p, idw.chunk_pairs) for p in prepared]
    powers = []

    def every(step: int) -> None:
        powers.append(float(model.power.detach()))

    losses = core.fit_keypoints(lambda: fields, model.parameters(), data, objective, cfg.iterations, cfg.learning_rate,
                           generator, every)
    model.eval()
    log = {"losses": losses, "power": float(model.power.detach()), "powers": powers, "keypoints": data.keypoints,
           "train_keypoints": int(len(data.train)), "heldout_keypoints": int(len(data.heldout)),
           "scenes": len(data.supports), "support_points": [int(len(x)) for x, _ in data.supports]}
    if len(data.heldout):
        held_q = core.jittered_queries(data, data.heldout, objective.retrieval_jitter_m, torch.Generator().manual_seed(12345))
        log["heldout_retrieval"] = {"dff_sharp": core.cross_scene_retrieval(fields, held_q),
                                    "idw": core.cross_scene_retrieval(core.idw_fields(data, idw.eps_m2), held_q),
                                    "jitter_m": objective.retrieval_jitter_m, "chance": 1.0 / len(data.heldout)}
    log["seconds"] = time.perf_counter() - start
    return model, log


class SharpIDWField(FeatureField):
    """A learned-power IDW field over one scene's support."""

    def __init__(self, model: SharpIDW, points: np.ndarray, features: np.ndarray, chunk_pairs: int, device: str = "cpu"):
        self.device = torch.device(device)
        self.model = model.to(self.device).eval().requires_grad_(False)
        self.chunk_pairs = chunk_pairs
        self.support_points = np.asarray(points, dtype=np.float32)
        self.prepared = self.model.prepare(torch.as_tensor(self.support_points, device=self.device),
                                           torch.as_tensor(np.asarray(features, dtype=np.float32), device=self.device))
        self.dim = int(self.prepared[-1].shape[1])

    def query(self, points: torch.Tensor) -> torch.Tensor:
        return self.model.query(points, self.prepared, self.chunk_pairs)

    def weights(self, points: torch.Tensor) -> torch.Tensor:
        """(Q, M) the normalised weights (d^2 + eps)^-p over ``support_points`` (rows sum to 1)."""
        centre, pc, aug, _, _ = self.prepared
        with torch.no_grad():
            qc = points.to(self.device, torch.float32) - centre
            q_aug = torch.cat([qc, (qc * qc).sum(1, keepdim=True), torch.ones_like(qc[:, :1])], dim=1)
            ld = (q_aug @ aug).clamp_min_(self.model.idw_eps_m2).log_()
            return torch.softmax(-self.model.power * ld, dim=1)


@FIELDS.register
class DFFSharpKind(FieldKind):
    name = "dff_sharp"
    description = "Control: DFF with weights 1/(d^2+eps)^p, the one power p learned by NAF's self-supervised objective; no attention."
    needs_pretraining = True

    def training_arrays(self, scene: SceneFeatures) -> list[np.ndarray]:
        return [scene.points, scene.fused_features]

    def hashed_config(self, cfg: FieldsConfig) -> object:
        import dataclasses

        return {"dff_sharp": dataclasses.asdict(cfg.dff_sharp), "objective": dataclasses.asdict(cfg.naf),
                "idw_eps_m2": cfg.idw.eps_m2, "max_support_points": cfg.idw.max_support_points}

    def model_from(self, constructor: dict) -> torch.nn.Module:
        return SharpIDW(**constructor)

    def pretrain(self, scenes: list[SceneFeatures], cfg: FieldsConfig, generator: torch.Generator,
                 device: str = "cpu") -> Pretrained:
        model, log = pretrain([(s.points, s.fused_features) for s in scenes], cfg.dff_sharp, cfg.naf, cfg.idw, generator, device)
        return Pretrained(self.name, model, log)

    def build(self, scene: SceneFeatures, cfg: FieldsConfig, pretrained: Pretrained | None = None,
              device: str = "cpu") -> FeatureField:
        if pretrained is None or not isinstance(pretrained.model, SharpIDW):
            raise NafBenchError("the dff_sharp field needs its learned power: pass FIELDS.get('dff_sharp').load_or_pretrain(...)")
        keep = thinned(scene.points, cfg.idw)
        return SharpIDWField(pretrained.model, scene.points[keep], scene.fused_features[keep], cfg.idw.chunk_pairs, device)
