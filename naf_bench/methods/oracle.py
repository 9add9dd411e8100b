"""The oracle: each row's ceiling, found from ground truth that no real method has (DESIGN.md section 4).

- Same object (demo and test grasp the same instance: the two monkey rows):
  the demo grasp moved rigidly by the true object pose,
  ``T = T_test_object @ inv(T_demo_object)`` applied to the palm position and
  rotation; the finger joints are the demo's.
- Another object (cross-object and functional rows): the demo synthesiser
  (:func:`naf_bench.optim.synthesis.synthesise_candidates`, as ``naf-bench
  make-demos`` runs it) in the settled test scene, on the demo's target part of
  the test object, with every object's surface in the penetration energy.

Either way the candidates go through the same select stage as every method
(the lowest-energy one the arm reaches) and the same lift test: the oracle
never sees a lift outcome before its grasp is chosen. It learns nothing (field
``dff`` only so the trial's field stage has something cheap to build; the
oracle ignores it), and its randomness comes from the trial's torch Generator.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from naf_bench.geometry import quat_to_mat, sample_surface
from naf_bench.methods import METHODS, GroundTruth, Method
from naf_bench.objects.parts import PART_NAMES
from naf_bench.optim.transfer import OptimResult


@dataclasses.dataclass
class OracleResult(OptimResult):
    """An :class:`OptimResult` that also keeps each candidate's exact grasp (no round trip through the float32
    hand parameters, which would clamp the joints into their soft limits)."""

    candidates: tuple[OptimResult, ...] = ()
    """Candidate ``k`` is restart ``k``: palm pose (world, m), joints (rad) and energy exactly as found."""


def object_pose(placed) -> np.ndarray:
    """4x4 world pose of a placed object (its rest pose in a settled scene; m)."""
    pose = np.eye(4)
    pose[:3, :3] = quat_to_mat(np.asarray(placed.quat, dtype=np.float64))
    pose[:3, 3] = np.asarray(placed.pos, dtype=np.float64)
    return pose


def moved_demo_grasp(truth: GroundTruth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The demo grasp carried by the true object motion: palm position (m) and rotation in the test world frame,
    joints unchanged (rad)."""
    motion = object_pose(truth.target) @ np.linalg.inv(object_pose(truth.demo_target))
    grasp = truth.demo.grasp
    return motion[:3, :3] @ grasp.position + motion[:3, 3], motion[:3, :3] @ grasp.rotation, grasp.joints.copy()


def surface_points(scene, target: str, parts, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """World points (m) on ``parts`` of ``target`` (3000) and on every object of ``scene`` (3000 on the target, 1500 on
    each other object), at the scene's rest poses; the same counts as the demo synthesis samples."""
    from naf_bench.objects.library import labelled_mesh

    part_pts, all_pts = None, []
    for placed in scene.objects:
        verts, faces, ids = labelled_mesh(placed.model)
        verts = verts @ quat_to_mat(placed.quat).T + np.asarray(placed.pos)
        if placed.model.name == target:
            wanted = np.isin(ids, [PART_NAMES.index(p) for p in parts])
            part_pts = sample_surface(verts, faces[wanted], 3000, rng)[0]
            all_pts.insert(0, sample_surface(verts, faces, 3000, rng)[0])
        else:
            all_pts.append(sample_surface(verts, faces, 1500, rng)[0])
    return part_pts, np.concatenate(all_pts)


def _batch(hand, candidates: list[OptimResult]) -> OracleResult:
    """One result holding every candidate as a restart (restart k = candidate k), the lowest-energy one winning."""
    energies = [c.energy for c in candidates]
    best = int(np.argmin(energies))
    params = torch.stack([c.params for c in candidates]).detach()
    terms = {name: [c.terms.get(name, float("nan")) for c in candidates] for name in candidates[best].terms}
    numbered = tuple(dataclasses.replace(c, restart_energies=energies, best_restart=k) for k, c in enumerate(candidates))
    winner = numbered[best]
    return OracleResult(params=winner.params, position=winner.position, rotation=winner.rotation, joints=winner.joints,
                        energy=winner.energy, terms=winner.terms, restart_energies=energies, best_restart=best,
                        restart_params=params, restart_terms=terms, trajectory=[params.cpu().numpy().copy()],
                        energy_history=[energies], candidates=numbered)


@dataclasses.dataclass(frozen=True)
class Oracle(Method):
    """The ceiling of each row (see the module docstring); reads the :class:`GroundTruth` the transfer stage gives it."""

    def transfer(self, hand, field, target_features, scene_points, cfg, generator: torch.Generator,
                 ground_truth: GroundTruth | None = None) -> OracleResult:
        """Candidates from ground truth, as an :class:`OracleResult` (energies: the synthesis energy of each hand in
        the test scene, so a moved demo grasp has one too)."""
        from naf_bench.optim.config import OptimConfig
        from naf_bench.optim.synthesis import geometric_energy, synthesise_candidates
        from naf_bench.optim.transfer import subsample

        if ground_truth is None:
            raise ValueError("the oracle needs the ground truth (the transfer stage passes it to methods that use it)")
        truth = ground_truth
        rng = np.random.default_rng(int(torch.randint(0, 2**62, (1,), generator=generator)))
        part_pts, all_pts = surface_points(truth.scene, truth.scene.target, truth.demo.target_parts, rng)
        if not truth.same_object:
            return _batch(hand, synthesise_candidates(hand, part_pts, all_pts, cfg.synthesis, generator))
        position, rotation, joints = moved_demo_grasp(truth)
        params = hand.pack(position[None], rotation[None], joints[None])
        part = torch.as_tensor(subsample(part_pts.astype(np.float32), 1500), dtype=hand.dtype)
        obj = torch.as_tensor(subsample(all_pts.astype(np.float32), cfg.synthesis.object_points), dtype=hand.dtype)
        energy = geometric_energy(hand, part, obj, 0.0, cfg.synthesis, OptimConfig())
        with torch.no_grad():
            total, terms = energy(hand.forward(params))
        moved = OptimResult(params=params[0], position=position, rotation=rotation, joints=joints, energy=float(total[0]),
                            terms={k: float(v[0]) for k, v in terms.items()}, restart_energies=[float(total[0])],
                            best_restart=0)
        return _batch(hand, [moved])

    def restart(self, hand, result: OracleResult, index: int) -> OptimResult:
        """Candidate ``index`` exactly as found (its palm pose and joints, not re-read from the hand parameters)."""
        return dataclasses.replace(result, params=result.restart_params[index].clone(), position=result.candidates[index].position,
                                   rotation=result.candidates[index].rotation, joints=result.candidates[index].joints,
                                   energy=result.restart_energies[index], terms=result.candidates[index].terms,
                                   best_restart=index)


ORACLE = METHODS.register(Oracle(
    "oracle", "Oracle (ceiling, uses ground truth): the demo grasp moved by the true object pose on the same object, "
              "else the demo synthesiser on the test object's demo part", field="dff", uses_ground_truth=True))
