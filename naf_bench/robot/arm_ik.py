"""Arm inverse kinematics: a world pose of the hand root (palm) -> the six UR10e joints, or why not.

The solver is dm_control's damped least squares
(:func:`dm_control.utils.inverse_kinematics.qpos_from_site_pose`) on the
flange site, whose target follows from the hand root's through the fixed
flange -> palm transform of the compiled model (wrist locked). Around it:

- starts: a fixed home configuration and its wrist/elbow variants, then
  ``ik_restarts`` random in-limit configurations from ``ik_seed``, so the same
  target always gives the same answer;
- limits: every UR10e joint spans at least 2 pi, so a solution's angles are
  wrapped by whole turns into range, nearest the home configuration;
- acceptance: the palm must land within ``ik_position_tol_m`` and
  ``ik_rotation_tol_rad`` (checked by MuJoCo's own FK), and the robot must keep
  ``ik_clearance_m`` from the table, floor and pedestal, and between links
  that do not touch at home;
- among accepted solutions the one nearest home (joint-space) wins; if none
  is accepted the result says why (beyond reach, no convergence, limits, or
  which geoms collide) instead of returning a wrong answer.

Objects are not part of the collision check (a grasp touches its object).
Measured with the default base at (-0.75, 0, 0): over the table centre the
palm can go down to 7 cm facing down (the forearm is 13.5 cm thick) and to
21 cm with the fingers hanging down (they are 19 cm long); palm-down poses
with the fingers along +x fail within about 0.3 m of the base, where the
flange would sit on top of it. Near full stretch (flange over 1.25 m from the
shoulder) the solver may stop short and reports "did not converge".
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.geometry import mat_to_quat
from naf_bench.robot.model import (
    ARM_BASE_BODY,
    ARM_JOINTS,
    FLANGE_SITE,
    UR10E_DH,
    UR10E_REACH_M,
    RobotConfig,
    RobotIndex,
)

HOME_ARM_QPOS = np.array([-0.2478, -1.5739, 1.6384, -1.6353, -1.5708, -0.2478])
"""Rest configuration (rad): elbow up, fingers pointing down, palm facing +x, palm 35 cm above the table at x = -0.05 m.

IK prefers the solution nearest it, and robot link pairs that are close here
(none are, except those joined by a joint) are never checked for self-collision."""
REACH_FORWARD_ARM_QPOS = np.array([-0.7971, -2.1216, 2.6597, -0.5381, 0.7737, 0.0])
"""Second fixed IK start (rad): elbow up, palm down, fingers along +x, palm 30 cm above x = -0.1 m."""


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK query. ``ok`` is False whenever ``arm_qpos`` would not put the palm on target."""

    ok: bool
    arm_qpos: np.ndarray | None
    """The six arm joints (rad, order ARM_JOINTS) when ok, else None."""
    reason: str
    """Empty when ok; otherwise why the target was refused."""
    position_error_m: float
    """Palm position error of the returned (or best rejected) configuration (m); inf if none converged."""
    rotation_error_rad: float
    """Palm orientation error of the returned (or best rejected) configuration (rad); inf if none converged."""
    starts_tried: int
    """How many starting configurations the solver ran from."""


def _rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    cos = (np.trace(r_a.T @ r_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


class ArmIK:
    """IK for the robot inside a compiled model (typically a :class:`~naf_bench.scene.world.World`'s).

    It keeps its own MjData, so solving never disturbs a running simulation.
    """

    def __init__(self, model: mujoco.MjModel, cfg: RobotConfig = RobotConfig()):
        from dm_control import (
            mujoco as dm_mujoco,  # heavy import, only where IK is used
        )
        from dm_control.mujoco import wrapper as dm_wrapper

        self.model = model
        self.cfg = cfg
        self.index = RobotIndex.from_model(model)
        self.physics = dm_mujoco.Physics.from_model(dm_wrapper.MjModel(model))
        self._data = self.physics.data.ptr
        self._lo = model.jnt_range[[model.joint(n).id for n in ARM_JOINTS], 0].copy()
        self._hi = model.jnt_range[[model.joint(n).id for n in ARM_JOINTS], 1].copy()
        base = model.body(ARM_BASE_BODY).id
        self._base_pos = model.body_pos[base].copy()
        # the shoulder axis sits d1 above the base; reach is measured from it
        mujoco.mj_kinematics(model, self._data)
        self._shoulder = self._data.xpos[base] + self._data.xmat[base].reshape(3, 3)[:, 2] * UR10E_DH["d"][0]
        # flange -> palm, fixed (wrist locked): palm = flange * offset
        r_f = self._data.site_xmat[self.index.flange_site_id].reshape(3, 3)
        p_f = self._data.site_xpos[self.index.flange_site_id]
        r_p = self._data.xmat[self.index.hand_root_body_id].reshape(3, 3)
        p_p = self._data.xpos[self.index.hand_root_body_id]
        self._palm_in_flange_rot = r_f.T @ r_p
        self._palm_in_flange_pos = r_f.T @ (p_p - p_f)
        self._robot_geoms, self._env_geoms = self._collision_geoms()
        self._self_pairs = self._self_collision_pairs()

    # -- geometry ---------------------------------------------------------------

    def _collision_geoms(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        base = m.body(ARM_BASE_BODY).id
        in_robot = np.zeros(m.nbody, dtype=bool)
        for b in range(m.nbody):
            k = b
            while k > 0 and k != base:
                k = m.body_parentid[k]
            in_robot[b] = k == base
        colliding = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        # geoms of bodies welded to the world (the base) never move: they cannot collide anew
        moving = m.body_weldid[m.geom_bodyid] != 0
        robot = np.flatnonzero(colliding & in_robot[m.geom_bodyid] & moving)
        env = np.flatnonzero(colliding & (m.geom_bodyid == 0))  # table, floor, pedestal
        return robot, env

    def _self_collision_pairs(self) -> list[tuple[int, int]]:
        """Robot geom pairs to keep apart: on different, non-adjacent bodies, and apart at home."""
        m, d = self.model, self._data
        self._set(HOME_ARM_QPOS, np.zeros(len(self.index.hand_qpos_adr)))
        hand_root = self.index.hand_root_body_id
        pairs = []
        for i, g1 in enumerate(self._robot_geoms):
            for g2 in self._robot_geoms[i + 1 :]:
                b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
                if b1 == b2 or m.body_parentid[b1] == b2 or m.body_parentid[b2] == b1:
                    continue
                # finger-finger and finger-palm contacts are the hand's own business (its contact pairs)
                if m.body_rootid[b1] == m.body_rootid[b2] and self._in_hand(b1, hand_root) and self._in_hand(b2, hand_root):
                    continue
                if mujoco.mj_geomDistance(m, d, g1, g2, self.cfg.ik_clearance_m, None) < self.cfg.ik_clearance_m:
                    continue
                pairs.append((int(g1), int(g2)))
        return pairs

    def _in_hand(self, body: int, hand_root: int) -> bool:
        m = self.model
        # the forearm, wrist and palm are rigid with the flange; "hand" means palm and fingers here
        k = body
        while k > 0:
            if k == hand_root:
                return True
            k = m.body_parentid[k]
        return False

    def _hand(self, hand_qpos) -> np.ndarray:
        if hand_qpos is None:
            return np.zeros(len(self.index.hand_qpos_adr))
        q = np.asarray(hand_qpos, dtype=np.float64)
        if q.shape != (len(self.index.hand_qpos_adr),) or not np.all(np.isfinite(q)):
            raise NafBenchError(f"hand_qpos must be {len(self.index.hand_qpos_adr)} finite joint angles (order HAND_JOINTS), got shape {q.shape}")
        return q

    def _set(self, arm_qpos: np.ndarray, hand_qpos: np.ndarray) -> None:
        d = self._data
        d.qpos[:] = self.model.qpos0
        d.qpos[self.index.arm_qpos_adr] = arm_qpos
        d.qpos[self.index.hand_qpos_adr] = hand_qpos
        mujoco.mj_kinematics(self.model, d)

    def collisions(self, arm_qpos, hand_qpos=None) -> list[str]:
        """Names of the geom pairs closer than the clearance at this configuration ("a|b")."""
        hand = self._hand(hand_qpos)
        self._set(np.asarray(arm_qpos, dtype=np.float64), hand)
        m, d, clear = self.model, self._data, self.cfg.ik_clearance_m
        hits = []
        for g1 in self._robot_geoms:
            for g2 in self._env_geoms:
                if mujoco.mj_geomDistance(m, d, int(g1), int(g2), clear, None) < clear:
                    hits.append(f"{m.geom(g1).name}|{m.geom(g2).name}")
        for g1, g2 in self._self_pairs:
            if mujoco.mj_geomDistance(m, d, g1, g2, clear, None) < clear:
                hits.append(f"{m.geom(g1).name}|{m.geom(g2).name}")
        return hits

    # -- kinematics ---------------------------------------------------------------

    def hand_root_pose(self, arm_qpos, hand_qpos=None) -> tuple[np.ndarray, np.ndarray]:
        """World position (m) and rotation matrix of the palm at ``arm_qpos`` (MuJoCo FK)."""
        hand = self._hand(hand_qpos)
        self._set(np.asarray(arm_qpos, dtype=np.float64), hand)
        b = self.index.hand_root_body_id
        return self._data.xpos[b].copy(), self._data.xmat[b].reshape(3, 3).copy()

    def flange_target(self, palm_pos: np.ndarray, palm_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The flange pose that puts the palm at (``palm_pos``, ``palm_rot``)."""
        r_f = palm_rot @ self._palm_in_flange_rot.T
        return palm_pos - r_f @ self._palm_in_flange_pos, r_f

    def _wrap(self, q: np.ndarray) -> np.ndarray | None:
        """Shift each angle by whole turns into its range, nearest home; None if impossible."""
        out = q.copy()
        for k in range(6):
            turns = np.round((HOME_ARM_QPOS[k] - q[k]) / (2 * np.pi))
            candidates = q[k] + 2 * np.pi * (turns + np.array([0.0, -1.0, 1.0]))
            ok = candidates[(candidates >= self._lo[k]) & (candidates <= self._hi[k])]
            if ok.size == 0:
                return None
            out[k] = ok[np.argmin(np.abs(ok - HOME_ARM_QPOS[k]))]
        return out

    def _starts(self) -> list[np.ndarray]:
        fixed = [HOME_ARM_QPOS, REACH_FORWARD_ARM_QPOS]
        rng = np.random.default_rng(self.cfg.ik_seed)
        lo = np.maximum(self._lo, -np.pi)
        hi = np.minimum(self._hi, np.pi)
        randoms = [rng.uniform(lo, hi) for _ in range(self.cfg.ik_restarts)]
        return [s.copy() for s in fixed] + randoms

    # -- solving ------------------------------------------------------------------

    def solve(self, target_pos, target_rot, hand_qpos=None) -> IKResult:
        # dm_control logs a warning for every start that does not converge; those are expected here
        absl = logging.getLogger("absl")
        level = absl.level
        absl.setLevel(logging.ERROR)
        try:
            return self._solve(target_pos, target_rot, hand_qpos)
        finally:
            absl.setLevel(level)

    def _solve(self, target_pos, target_rot, hand_qpos=None) -> IKResult:
        from dm_control.utils.inverse_kinematics import qpos_from_site_pose

        """Arm joints that put the palm at ``target_pos`` (m, world) with rotation ``target_rot``.

        ``target_rot``: a 3x3 rotation matrix or a quaternion (w, x, y, z).
        ``hand_qpos``: the 22 finger joints assumed in the collision check (default all zero).
        """
        target_pos = np.asarray(target_pos, dtype=np.float64)
        rot = np.asarray(target_rot, dtype=np.float64)
        if rot.shape == (4,):
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, rot / np.linalg.norm(rot))
            rot = mat.reshape(3, 3)
        if target_pos.shape != (3,) or rot.shape != (3, 3) or not (np.all(np.isfinite(target_pos)) and np.all(np.isfinite(rot))):
            raise NafBenchError("IK target must be a position (3,) and a rotation (3x3 matrix or w,x,y,z quaternion), all finite")
        if abs(np.linalg.det(rot) - 1.0) > 1e-6 or np.abs(rot.T @ rot - np.eye(3)).max() > 1e-6:
            raise NafBenchError("IK target rotation is not a rotation matrix (R^T R = I, det 1)")
        hand = self._hand(hand_qpos)

        flange_pos, flange_rot = self.flange_target(target_pos, rot)
        reach = float(np.linalg.norm(flange_pos - self._shoulder))
        if reach > UR10E_REACH_M + 0.05:
            return IKResult(False, None, f"beyond reach: flange target {reach:.3f} m from the shoulder, UR10e reach {UR10E_REACH_M} m", np.inf, np.inf, 0)
        flange_quat = mat_to_quat(flange_rot)

        # rejected candidates by how far they got: 0 limits, 1 no convergence, 2 collision
        rejected: list[tuple[int, float, float, float, str]] = []
        accepted: list[tuple[float, np.ndarray, float, float]] = []
        starts = self._starts()
        for start in starts:
            self._set(start, hand)
            qpos_from_site_pose(
                self.physics,
                FLANGE_SITE,
                target_pos=flange_pos,
                target_quat=flange_quat,
                joint_names=list(ARM_JOINTS),
                tol=1e-12,
                max_steps=self.cfg.ik_max_steps,
                inplace=True,
            )  # its own error measure mixes metres and radians: re-measured on the palm below
            q = self._wrap(self._data.qpos[self.index.arm_qpos_adr].copy())
            if q is None:
                rejected.append((0, np.inf, np.inf, np.inf, "outside joint limits"))
                continue
            pos, mat = self.hand_root_pose(q, hand)
            pos_err = float(np.linalg.norm(pos - target_pos))
            rot_err = _rotation_angle(mat, rot)
            if pos_err > self.cfg.ik_position_tol_m or rot_err > self.cfg.ik_rotation_tol_rad:
                reason = f"did not converge: best palm error {pos_err * 1000:.1f} mm, {np.degrees(rot_err):.2f} deg"
                rejected.append((1, pos_err + rot_err, pos_err, rot_err, reason))
                continue
            hits = self.collisions(q, hand)
            if hits:
                rejected.append((2, len(hits), pos_err, rot_err, "every solution collides; fewest contacts: " + ", ".join(hits[:4])))
                continue
            accepted.append((float(np.linalg.norm(q - HOME_ARM_QPOS)), q, pos_err, rot_err))
        if accepted:
            accepted.sort(key=lambda item: item[0])
            _, q, pos_err, rot_err = accepted[0]
            return IKResult(True, q, "", pos_err, rot_err, len(starts))
        # report the furthest-got rejection: collisions beat non-convergence beat limits
        _, _, pos_err, rot_err, reason = max(rejected, key=lambda r: (r[0], -r[1]))
        return IKResult(False, None, reason, pos_err, rot_err, len(starts))
