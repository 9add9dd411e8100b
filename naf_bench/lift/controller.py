"""The lift test's grasp controller: one for every method and for the demos; it sees only the grasp.

A grasp's finger joints say where each finger should end up; a transferred
grasp's are often flatter than the demo's (0.17-0.21 rad off, DESIGN.md
section 6), so the controller does not stop at them. It closes to contact:

1. pre-shape: every finger joint ``open_fraction`` of the way from its grasp
   angle to the flat hand (0 rad);
2. close (``close_time_s``): every joint's target from the pre-shape to its
   grasp angle, all arriving together (a finger that arrives early pushes the
   object before the others oppose it: docs/lift_test.md);
3. squeeze (``squeeze_time_s``): the closing joints (:data:`CLOSE_DIRECTION`)
   go on towards grasp + ``close_overshoot_rad`` (clipped to the joint range);
   the other joints (abduction, the little finger's metacarpal, the thumb's
   rotation, middle and distal joints) stay at the grasp;
4. contact, in 2 and 3: when a finger's closing links first touch the target,
   that finger's closing joints stop at their angle then + ``contact_margin_rad``;
5. grip effort: from the close on, every finger servo's target stays within
   ``grip_max_error_rad`` of its joint angle, so no actuator pushes harder than
   kp x that (:meth:`naf_bench.robot.model.RobotIndex.set_targets`).

Closing directions are fixed by the hand's kinematics: J2, J1, J0 of the four
fingers flex positive; of the thumb THJ3 (and the small THJ2) move the tip
towards the index and middle tips in every committed demo, while THJ4, THJ1
and THJ0 move it towards or away depending on the pose, so they are held.
Joint vectors: 22 angles (rad), order :data:`HAND_JOINTS`; times from the
start of the close (s).
"""

from __future__ import annotations

import mujoco
import numpy as np

from naf_bench.hand.constants import FINGER_JOINTS, FINGER_LINKS, FINGERS, HAND_JOINTS
from naf_bench.lift.config import LiftConfig

_CLOSING = {f"robot0:{f.upper()}J{k}": 1.0 for f in ("ff", "mf", "rf", "lf") for k in (2, 1, 0)}
_CLOSING.update({"robot0:THJ3": 1.0, "robot0:THJ2": 1.0})
CLOSE_DIRECTION = np.array([_CLOSING.get(j, 0.0) for j in HAND_JOINTS])
"""(22,) sign in which each joint closes the hand (+1), or 0 for a joint held at its grasp angle."""

FINGER_OF_JOINT = np.array([next(i for i, f in enumerate(FINGERS) if j in FINGER_JOINTS[f]) for j in HAND_JOINTS])
"""(22,) index into FINGERS of each joint's finger."""


def closing_links() -> dict[str, tuple[str, ...]]:
    """Per finger, the bodies its closing joints move (one joint per body: from the first closing joint outwards).

    The knuckles, the little finger's metacarpal and the thumb's base are not in it: with the palm they are the
    hand links a pre-grasp may not bury (``penetration``)."""
    out = {}
    for f in FINGERS:
        first = next((k for k, j in enumerate(FINGER_JOINTS[f]) if CLOSE_DIRECTION[HAND_JOINTS.index(j)] != 0), None)
        out[f] = FINGER_LINKS[f][first:] if first is not None else ()
    return out


def finger_of_geom(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) int: index into FINGERS of the closing link a geom belongs to, -1 for any other geom."""
    of_body = np.full(model.nbody, -1, dtype=np.int64)
    for i, f in enumerate(FINGERS):
        for name in closing_links()[f]:
            of_body[model.body(name).id] = i
    return of_body[model.geom_bodyid]


def preshape(grasp_joints: np.ndarray, open_fraction: float) -> np.ndarray:
    """The pre-grasp hand: every joint ``open_fraction`` of the way from the grasp to the flat hand (0 rad)."""
    return (1.0 - open_fraction) * np.asarray(grasp_joints, dtype=np.float64)


def _smooth(a: float) -> float:
    """Cosine ease from 0 to 1 over a in [0, 1] (zero speed at both ends)."""
    return 0.5 - 0.5 * np.cos(np.pi * a)


class FingerCloser:
    """Finger targets of the close for one grasp, capped per finger at contact with the target."""

    def __init__(self, grasp_joints: np.ndarray, joint_ranges: np.ndarray, cfg: LiftConfig):
        q = np.asarray(grasp_joints, dtype=np.float64)
        self.cfg = cfg
        self.grasp = q
        """The grasp's joints (22, rad)."""
        self.start = preshape(q, cfg.open_fraction)
        """Pre-shape joints (22, rad)."""
        self.end = np.clip(q + cfg.close_overshoot_rad * CLOSE_DIRECTION, joint_ranges[:, 0], joint_ranges[:, 1])
        """Where each closing joint aims if nothing stops it (22, rad); held joints: the grasp angle."""
        self.sign = np.where(CLOSE_DIRECTION != 0, CLOSE_DIRECTION, np.sign(self.end - self.start))
        """Direction each joint's target moves in during the close (22; +-1 or 0)."""
        self.travel = np.maximum(self.sign * (self.end - self.start), 0.0)
        """Travel of each joint's target from the pre-shape to its end (22, rad, >= 0)."""
        self.to_grasp = np.minimum(np.maximum(self.sign * (q - self.start), 0.0), self.travel)
        """The part of the travel that reaches the grasp angle (22, rad, >= 0)."""
        self.cap = np.full(len(HAND_JOINTS), np.inf)
        """Travel limit set at each finger's first contact (22, rad)."""
        self.contact_s: dict[str, float | None] = {f: None for f in FINGERS}
        """Time from the start of the close to each finger's first contact with the target (s), None if none."""

    def targets(self, t_s: float) -> np.ndarray:
        """Finger joint targets (22, rad) ``t_s`` seconds after the start of the close.

        Close (``close_time_s``): every joint from the pre-shape to the grasp, all arriving together; squeeze (the
        next ``squeeze_time_s``): the closing joints on towards their end. Both smooth (cosine) and capped per
        finger at contact."""
        a = min(max(t_s / self.cfg.close_time_s, 0.0), 1.0)
        b = min(max((t_s - self.cfg.close_time_s) / self.cfg.squeeze_time_s, 0.0), 1.0) if self.cfg.squeeze_time_s > 0 else 1.0
        s = _smooth(a) * self.to_grasp + _smooth(b) * (self.travel - self.to_grasp)
        return self.start + self.sign * np.minimum(s, self.cap)

    def touch(self, touching: np.ndarray, hand_qpos: np.ndarray, t_s: float) -> None:
        """Cap the fingers that touch the target (``touching``: (5,) bool, order FINGERS) for the first time, at
        their joint angles ``hand_qpos`` (22, rad) + the contact margin."""
        for i in np.flatnonzero(touching):
            f = FINGERS[i]
            if self.contact_s[f] is not None:
                continue
            self.contact_s[f] = float(t_s)
            mine = (FINGER_OF_JOINT == i) & (CLOSE_DIRECTION != 0)
            self.cap[mine] = CLOSE_DIRECTION[mine] * (hand_qpos[mine] - self.start[mine]) + self.cfg.contact_margin_rad

    def summary(self, hand_qpos: np.ndarray) -> dict:
        """Measures of the close, from the joint angles at its end (22, rad)."""
        flex = CLOSE_DIRECTION != 0
        return {"fingers_touching": [f for f in FINGERS if self.contact_s[f] is not None],
                "finger_contact_s": dict(self.contact_s),
                "closed_flexion_mean_rad": float(np.mean(CLOSE_DIRECTION[flex] * hand_qpos[flex])),
                "grasp_flexion_mean_rad": float(np.mean(CLOSE_DIRECTION[flex] * self.grasp[flex]))}


def fingers_touching(data: mujoco.MjData, finger_geom: np.ndarray, object_of_geom: np.ndarray, object_id: int) -> np.ndarray:
    """(5,) bool, order FINGERS: the finger's closing links touch object ``object_id`` now."""
    out = np.zeros(len(FINGERS), dtype=bool)
    if data.ncon == 0:
        return out
    g = data.contact.geom
    f1, f2 = finger_geom[g[:, 0]], finger_geom[g[:, 1]]
    o1, o2 = object_of_geom[g[:, 0]], object_of_geom[g[:, 1]]
    out[f1[(f1 >= 0) & (o2 == object_id)]] = True
    out[f2[(f2 >= 0) & (o1 == object_id)]] = True
    return out
