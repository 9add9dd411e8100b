"""Names of the Shadow Hand's joints, links, actuators and fingertips, grouped by finger.

The names are those of the gymnasium-robotics MJCF (prefix ``robot0:``).
Its numbering is off by one from Shadow's own: J0 is the distal joint, J1 the
middle, J2 the knuckle flexion, J3 the abduction, LFJ4 the little finger's
metacarpal, THJ4..THJ0 the thumb (base rotation to distal flexion).

Frames: the hand root is the palm body. Its -y axis is the palm normal (the
side that grasps), +z points along the fingers, +x towards the thumb.
"""

from __future__ import annotations

PREFIX = "robot0:"
"""Name prefix of every element of the gymnasium-robotics hand."""

HAND_ROOT_BODY = "robot0:palm"
"""The body whose world pose the torch model's translation + rotation parametrise.

It is also the body the arm IK places: IK(target pose of this body) -> arm joints.
"""

HAND_MOUNT_BODY = "robot0:hand mount"
"""The hand's outermost body; the robot composition bolts it onto the UR10e flange."""

FINGERS = ("ff", "mf", "rf", "lf", "th")
"""Finger keys: first (index), middle, ring, little, thumb."""

_KNUCKLE_TO_TIP = ("knuckle", "proximal", "middle", "distal")
FINGER_LINKS: dict[str, tuple[str, ...]] = {
    finger: tuple(PREFIX + finger + body for body in bodies)
    for finger, bodies in (("ff", _KNUCKLE_TO_TIP), ("mf", _KNUCKLE_TO_TIP), ("rf", _KNUCKLE_TO_TIP),
                           ("lf", ("metacarpal",) + _KNUCKLE_TO_TIP), ("th", ("base", "proximal", "hub", "middle", "distal")))
}
"""The bodies of each finger, from the palm outwards ("robot0:ffknuckle" ... "robot0:thdistal")."""

FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    finger: tuple(f"{PREFIX}{finger.upper()}J{k}" for k in reversed(range(len(links)))) for finger, links in FINGER_LINKS.items()
}
"""The joints of each finger, from the palm outwards, one a body ("robot0:FFJ3" moves the knuckle ... "robot0:FFJ0" the distal)."""

HAND_JOINTS: tuple[str, ...] = tuple(j for f in FINGERS for j in FINGER_JOINTS[f])
"""The 22 optimised finger joints, in the order of the torch model's joint vector."""

WRIST_JOINTS = ("robot0:WRJ1", "robot0:WRJ0")
"""The 2 wrist joints, locked as in the paper: WRJ1 radial/ulnar deviation (about y), WRJ0 flexion (about x; positive towards the palm side)."""

HAND_LINKS: tuple[str, ...] = (HAND_ROOT_BODY,) + tuple(b for f in FINGERS for b in FINGER_LINKS[f])
"""The palm and every finger body: the links the torch model moves (23)."""

DISTAL_LINKS = tuple(FINGER_LINKS[f][-1] for f in FINGERS)
"""Fingertip links (query points weighted x4)."""

MIDDLE_LINKS = tuple(FINGER_LINKS[f][-2] for f in FINGERS)
"""Middle phalanx links (query points weighted x3.2)."""

FINGERTIP_SITES: dict[str, str] = {finger: f"{PREFIX}S_{finger}tip" for finger in FINGERS}
"""A site at the end of each fingertip."""

COUPLED_JOINTS: tuple[tuple[str, str], ...] = (
    ("robot0:FFJ1", "robot0:FFJ0"),
    ("robot0:MFJ1", "robot0:MFJ0"),
    ("robot0:RFJ1", "robot0:RFJ0"),
    ("robot0:LFJ1", "robot0:LFJ0"),
)
"""(J1, J0) pairs tied by a tendon: only J1 is actuated, J0 follows.

The MJCF's coupling tendon holds 0.00705 J0 - 0.00805 J1 within +-0.001 m,
i.e. J0 = 1.142 J1 +- 0.142 rad.
"""

COUPLING_COEF_J0 = 0.00705
"""Moment arm of J0 in the coupling and flexion tendons (m/rad)."""
COUPLING_COEF_J1 = 0.00805
"""Moment arm of J1 in the coupling and flexion tendons (m/rad)."""
COUPLING_SLACK_M = 0.001
"""Half-width of the coupling tendon's length range (m)."""

ACTUATED_JOINTS: tuple[str, ...] = tuple(j for j in HAND_JOINTS if j not in {c[1] for c in COUPLED_JOINTS})
"""The 18 finger joints with a position actuator (all but the four tendon-driven J0)."""

HAND_ACTUATORS: tuple[str, ...] = tuple(j.replace(PREFIX, PREFIX + "A_") for j in ACTUATED_JOINTS)
"""The 18 finger actuators, in the order of :data:`ACTUATED_JOINTS` (the 2 wrist actuators are removed with the wrist lock)."""
