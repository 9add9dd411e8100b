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
- ``closure`` (when part normals are given; dimensionless): the norm of the
  sum of the outward surface normals at the five fingertips and the palm, each
  normal a soft nearest-point average (``closure_softness_m``) so that it
  turns smoothly as a contact slides. Unit pushes along those normals cancel
  only when the fingers oppose the thumb and palm across the part: without
  this term most synthesised hands touch the part from one side and drop it;
- ``tilt`` (rad): how far the palm normal tilts beyond ``max_palm_tilt_deg``
  from straight down (the paper's grasps come from the top);
- ``spen`` and ``pose``: as in the transfer optimiser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from naf_bench.hand.constants import DISTAL_LINKS, HAND_LINKS, HAND_ROOT_BODY
from naf_bench.hand.model import HandModel, HandState
from naf_bench.optim.config import OptimConfig, SynthesisConfig
from naf_bench.optim.transfer import OptimResult, initial_params, optimise_hands, physics_terms, subsample


@dataclass(frozen=True)
class SynthesisSurface:
    """What the synthesis energy reads of a settled scene: surface samples in the world frame (m)."""

    part_points: np.ndarray
    """(N, 3) points on the demo's parts of the target."""
    part_normals: np.ndarray
    """(N, 3) outward unit normals at ``part_points``."""
    object_points: np.ndarray
    """(M, 3) points on every object, the target included, that the hand must not enter."""

    @staticmethod
    def sample(scene, target: str, parts, rng: np.random.Generator) -> "SynthesisSurface":
        """Samples of ``scene`` at its rest poses: 3000 on the target's ``parts``, 3000 over its whole surface, then
        1500 on each other object, drawn from ``rng`` in that order."""
        from naf_bench.geometry import face_normals, quat_to_mat, sample_surface
        from naf_bench.objects.library import labelled_mesh
        from naf_bench.objects.parts import PART_NAMES

        def world_mesh(placed):
            verts, faces, ids = labelled_mesh(placed.model)
            return verts @ quat_to_mat(np.asarray(placed.quat)).T + np.asarray(placed.pos), faces, ids

        by_name = {placed.model.name: placed for placed in scene.objects}
        if target not in by_name:
            raise KeyError(f"no object {target!r} in scene {scene.name!r}")
        verts, faces, ids = world_mesh(by_name[target])
        wanted = np.isin(ids, [PART_NAMES.index(p) for p in parts])
        if not wanted.any():
            raise ValueError(f"object {target!r} has no part {', '.join(parts)}")
        part_points, face = sample_surface(verts, faces[wanted], 3000, rng)
        part_normals = face_normals(verts, faces[wanted])[face]
        object_points = [sample_surface(verts, faces, 3000, rng)[0]]
        for placed in scene.objects:
            if placed.model.name != target:
                v, f, _ = world_mesh(placed)
                object_points.append(sample_surface(v, f, 1500, rng)[0])
        return SynthesisSurface(part_points, part_normals, np.concatenate(object_points))


def palm_tilt(rotation: torch.Tensor) -> torch.Tensor:
    """Angle (rad, (B,)) between the palm normal (palm -y) of palms ``rotation`` (B, 3, 3) and straight down."""
    return torch.acos(rotation[..., 2, 1].clamp(-1.0 + 1e-7, 1.0 - 1e-7))


def _link_index(name: str) -> int:
    return HAND_LINKS.index(name)


def soft_normals(contacts: torch.Tensor, part_points: torch.Tensor, part_normals: torch.Tensor, softness_m: float) -> torch.Tensor:
    """Outward surface normal (B, C, 3) near each contact (B, C, 3): the part normals (P, 3) averaged with weights
    softmax(-d^2 / softness^2) over the contact's distances d to the part points (P, 3), then made unit length."""
    d2 = torch.cdist(contacts, part_points[None].expand(len(contacts), -1, -1)) ** 2  # (B, C, P)
    d2 = d2 - d2.min(dim=-1, keepdim=True).values  # the nearest point has weight 1 before normalising
    weights = torch.softmax(-d2 / softness_m**2, dim=-1)
    normals = weights @ part_normals
    return normals / normals.norm(dim=-1, keepdim=True).clamp_min(1e-9)


def geometric_energy(hand: HandModel, part_points: torch.Tensor, object_points: torch.Tensor, table_z: float,
                     cfg: SynthesisConfig, opt_cfg: OptimConfig, part_normals: torch.Tensor | None = None):
    """The synthesis energy as a function of a hand state (see the module docstring); ``part_normals`` (P, 3), the
    outward unit normals at ``part_points``, switch the closure term on."""
    tip_masks = [hand.query_link == _link_index(link) for link in DISTAL_LINKS]
    palm_mask = hand.query_link == _link_index(HAND_ROOT_BODY)

    def energy(state: HandState, step: int | None = None):
        q = hand.query_points(state)  # (B, Q, 3)
        tips = torch.stack([q[:, m].mean(dim=1) for m in tip_masks], dim=1)  # (B, 5, 3)
        palm = q[:, palm_mask].mean(dim=1, keepdim=True)  # (B, 1, 3)
        d_tips = torch.cdist(tips, part_points[None].expand(len(q), -1, -1)).min(dim=-1).values.mean(dim=-1)
        d_palm = torch.cdist(palm, part_points[None].expand(len(q), -1, -1)).min(dim=-1).values[:, 0]
        terms = physics_terms(hand, state, object_points, opt_cfg)
        terms["contact"] = d_tips + 0.5 * d_palm
        terms["table"] = (table_z + cfg.table_clearance_m - q[..., 2]).clamp_min(0.0).sum(-1)
        terms["tilt"] = (palm_tilt(state.root_rot) - math.radians(cfg.max_palm_tilt_deg)).clamp_min(0.0)
        total = (cfg.w_contact * terms["contact"] + cfg.w_pen * terms["pen"] + cfg.w_table * terms["table"]
                 + cfg.w_spen * terms["spen"] + cfg.w_pose * terms["pose"] + cfg.w_tilt * terms["tilt"])
        if part_normals is not None:
            normals = soft_normals(torch.cat([tips, palm], dim=1), part_points, part_normals, cfg.closure_softness_m)
            terms["closure"] = normals.sum(dim=1).norm(dim=-1)
            total = total + cfg.w_closure * terms["closure"]
        return total, terms

    return energy


def subsample_with_normals(points: np.ndarray, normals: np.ndarray | None, n: int, dtype) -> tuple[torch.Tensor, torch.Tensor | None]:
    """The deterministic ``n``-point subsample of ``points`` (:func:`subsample`) and the same rows of ``normals``."""
    points = np.asarray(points, np.float32)
    if normals is None:
        return torch.as_tensor(subsample(points, n), dtype=dtype), None
    both = subsample(np.concatenate([points, np.asarray(normals, np.float32)], axis=1), n)
    return torch.as_tensor(both[:, :3], dtype=dtype), torch.as_tensor(both[:, 3:], dtype=dtype)


def energy_for(hand: HandModel, surface: SynthesisSurface, cfg: SynthesisConfig, opt_cfg: OptimConfig, table_z: float = 0.0):
    """The synthesis energy of ``surface``, on the deterministic subsamples it is always evaluated on."""
    part, normals = subsample_with_normals(surface.part_points, surface.part_normals, 1500, hand.dtype)
    obj = torch.as_tensor(subsample(np.asarray(surface.object_points, np.float32), cfg.object_points), dtype=hand.dtype)
    return geometric_energy(hand, part, obj, table_z, cfg, opt_cfg, normals)


def synthesise_candidates(hand: HandModel, surface: SynthesisSurface, cfg: SynthesisConfig,
                          generator: torch.Generator, table_z: float = 0.0) -> list[OptimResult]:
    """One round: ``cfg.restarts`` hands optimised against ``surface`` (world, m), returned lowest energy first."""
    opt_cfg = OptimConfig(restarts=cfg.restarts, steps=cfg.steps, lr=cfg.lr, init="cone", init_distance_m=cfg.init_distance_m,
                          init_cone_deg=cfg.init_cone_deg, init_elevation_deg=cfg.init_elevation_deg,
                          joint_lr_scale=cfg.joint_lr_scale, early_stop_tolerance=0.0)  # every step, as the demos were made
    init = initial_params(hand, np.asarray(surface.part_points, np.float64).mean(axis=0), opt_cfg, generator)
    energy = energy_for(hand, surface, cfg, opt_cfg, table_z)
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
