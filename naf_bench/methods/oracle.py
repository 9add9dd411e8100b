"""The oracle: each row's ceiling, found from ground truth that no real method has (DESIGN.md section 4).

- Same object (demo and test grasp the same instance: the two monkey rows):
  the demo grasp moved rigidly by the true object pose,
  ``T = T_test_object @ inv(T_demo_object)`` applied to the palm position and
  rotation; the finger joints are the demo's.
- Another object (cross-object and functional rows): the demo synthesiser
  (:func:`naf_bench.optim.synthesis.synthesise_candidates`, ``synthesis.oracle_rounds``
  rounds as ``naf-bench make-demos`` runs it) in the settled test scene, on the
  demo's target part of the test object, with every object's surface in the
  penetration energy.

Like ``make-demos``, and unlike every method, the oracle chooses by physics
(``selects_by_lift``): the select stage lift-tests its reachable candidates,
lowest energy first, in the test scene and executes the first that succeeds.
So the oracle row measures whether the row is solvable at all: a grasp on the
demo's part that this controller lifts, in this scene. It learns nothing (field
``dff`` only so the trial's field stage has something cheap to build; the
oracle ignores it), and its randomness comes from the trial's torch Generator.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from naf_bench.geometry import quat_to_mat
from naf_bench.methods import METHODS, GroundTruth, Method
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
                 ground_truth: GroundTruth | None = None, demo_grasp=None, demo_distances=None) -> OracleResult:
        """Candidates from ground truth, as an :class:`OracleResult` (energies: the synthesis energy of each hand in
        the test scene, so a moved demo grasp has one too)."""
        from naf_bench.optim.config import OptimConfig
        from naf_bench.optim.synthesis import SynthesisSurface, energy_for, synthesise_candidates

        if ground_truth is None:
            raise ValueError("the oracle needs the ground truth (the transfer stage passes it to methods that use it)")
        truth = ground_truth
        rng = np.random.default_rng(int(torch.randint(0, 2**62, (1,), generator=generator)))
        surface = SynthesisSurface.sample(truth.scene, truth.scene.target, truth.demo.target_parts, rng)
        if not truth.same_object:
            rounds = [synthesise_candidates(hand, surface, cfg.synthesis, generator) for _ in range(cfg.synthesis.oracle_rounds)]
            return _batch(hand, [cand for batch in rounds for cand in batch])
        position, rotation, joints = moved_demo_grasp(truth)
        params = hand.pack(position[None], rotation[None], joints[None])
        energy = energy_for(hand, surface, cfg.synthesis, OptimConfig())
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
              "else the demo synthesiser on the test object's demo part; the first candidate that lifts is executed",
    field="dff", uses_ground_truth=True, selects_by_lift=True))
