"""Demo-grasp synthesis: grasps on a demo part found by optimisation against the object's geometry.

The demos of the paper's tables are never typed in: hands are optimised so
that their fingertips and palm reach the target part's surface without
penetrating any object or the table, and the candidates (lowest energy first)
are executed by the lift test until one succeeds.

Energy of a hand (all terms (B,), m unless noted):

- ``contact``: mean distance from each fingertip (the centroid of its distal
  link's query points) to the nearest point of the target part, plus half the
  palm centroid's distance;
- ``pen``: summed depth of object surface points inside the hand (E_pen);
- ``table``: summed depth of query points below ``table_clearance_m`` above
  the table top;
- ``spen`` and ``pose``: as in the transfer optimiser.
"""

from __future__ import annotations

import numpy as np
import torch

from naf_bench.hand.constants import DISTAL_LINKS, HAND_LINKS, HAND_ROOT_BODY
from naf_bench.hand.model import HandModel, HandState
from naf_bench.optim.config import OptimConfig, SynthesisConfig
from naf_bench.optim.transfer import OptimResult, initial_params, optimise_hands, physics_terms, subsample


def _link_index(name: str) -> int:
    return HAND_LINKS.index(name)


def geometric_energy(hand: HandModel, part_points: torch.Tensor, object_points: torch.Tensor, table_z: float,
                     cfg: SynthesisConfig, opt_cfg: OptimConfig):
    """The synthesis energy as a function of a hand state (see the module docstring)."""
    tip_masks = [hand.query_link == _link_index(link) for link in DISTAL_LINKS]
    palm_mask = hand.query_link == _link_index(HAND_ROOT_BODY)

    def energy(state: HandState):
        q = hand.query_points(state)  # (B, Q, 3)
        tips = torch.stack([q[:, m].mean(dim=1) for m in tip_masks], dim=1)  # (B, 5, 3)
        palm = q[:, palm_mask].mean(dim=1, keepdim=True)  # (B, 1, 3)
        d_tips = torch.cdist(tips, part_points[None].expand(len(q), -1, -1)).min(dim=-1).values.mean(dim=-1)
        d_palm = torch.cdist(palm, part_points[None].expand(len(q), -1, -1)).min(dim=-1).values[:, 0]
        terms = physics_terms(hand, state, object_points, opt_cfg)
        terms["contact"] = d_tips + 0.5 * d_palm
        terms["table"] = (table_z + cfg.table_clearance_m - q[..., 2]).clamp_min(0.0).sum(-1)
        total = (cfg.w_contact * terms["contact"] + cfg.w_pen * terms["pen"] + cfg.w_table * terms["table"]
                 + cfg.w_spen * terms["spen"] + cfg.w_pose * terms["pose"])
        return total, terms

    return energy


def synthesise_candidates(hand: HandModel, part_points: np.ndarray, object_points: np.ndarray, cfg: SynthesisConfig,
                          generator: torch.Generator, table_z: float = 0.0) -> list[OptimResult]:
    """One round: ``cfg.restarts`` hands optimised against the geometry, returned lowest energy first.

    ``part_points``: surface points of the target part (N, 3), world, m;
    ``object_points``: surface points of every object the hand must not enter.
    """
    opt_cfg = OptimConfig(restarts=cfg.restarts, steps=cfg.steps, lr=cfg.lr, init_distance_m=cfg.init_distance_m,
                          init_cone_deg=cfg.init_cone_deg, init_elevation_deg=cfg.init_elevation_deg,
                          joint_lr_scale=cfg.joint_lr_scale)
    part = torch.as_tensor(subsample(np.asarray(part_points, np.float32), 1500), dtype=hand.dtype)
    obj = torch.as_tensor(subsample(np.asarray(object_points, np.float32), cfg.object_points), dtype=hand.dtype)
    init = initial_params(hand, np.asarray(part_points, np.float64).mean(axis=0), opt_cfg, generator)
    energy = geometric_energy(hand, part, obj, table_z, cfg, opt_cfg)
    # optimise the whole batch once, then split it into one result per restart, best first
    batch = optimise_hands(hand, init, energy, opt_cfg)
    final = batch.trajectory[-1]
    order = np.argsort(batch.restart_energies)
    results = []
    with torch.no_grad():
        for k in order:
            params = torch.as_tensor(final[k: k + 1], dtype=hand.dtype)
            state = hand.forward(params)
            total, terms = energy(state)
            pos, rot, joints = hand.unpack(params)
            u, _, vt = np.linalg.svd(rot[0].double().numpy())
            results.append(OptimResult(params=params[0], position=pos[0].double().numpy(), rotation=u @ vt,
                                       joints=joints[0].double().numpy(), energy=float(total[0]),
                                       terms={n: float(v[0]) for n, v in terms.items()},
                                       restart_energies=batch.restart_energies, best_restart=int(k)))
    return results
