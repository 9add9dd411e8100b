"""Toy animals: monkey (sitting), horse, giraffe, rhino, dinosaur.

Object frame of every animal: z up, standing on z = 0, the head towards +x;
its left side is +y and its right side -y (so the monkey's right arm lies on
-y). Parts share one vocabulary: the upper trunk is "back" (faces whose
outward normal is less than ~12 degrees below horizontal on a quadruped; the
rear half of the monkey's torso), the rest of the trunk "belly"; then "head",
"face", "neck", "leg", "left_arm", "right_arm", "tail", "horn", "ear".
Sizes are toy sizes (15-30 cm), masses those of hollow plastic toys (g).
"""

from __future__ import annotations

import numpy as np

from naf_bench.objects.build import Blueprint
from naf_bench.objects.generator import Variation, category
from naf_bench.objects.shapes import Ellipsoid, LabelSplit, RoundCone, chain, rotation_xyz

QUADRUPED_BACK = LabelSplit(axis=(0.0, 0.0, 1.0), min_cos=-0.2, label="back")
"""A quadruped's trunk is "back" where its outward normal points up or sideways, "belly" underneath."""
MONKEY_BACK = LabelSplit(axis=(-1.0, 0.0, 0.0), min_cos=0.0, label="back")
"""The rear half of the monkey's torso (it faces +x) is its "back", the front half its "belly"."""


def _colours(body, **others) -> dict:
    base = {"back": body, "belly": body, "leg": body, "neck": body, "head": body, "tail": body,
            "left_arm": body, "right_arm": body, "ear": body, "face": body, "horn": body}
    base.update(others)
    return base


def _legs(front_x, back_x, half_width, hip_z, top_r, bottom_r, label="leg"):
    """Four straight legs from hip height to the ground, each ending in a rounded foot."""
    solids = []
    for x in (front_x, back_x):
        for side in (1.0, -1.0):
            y = side * half_width
            solids.append(RoundCone(label, start=(x, y, hip_z), end=(x, y * 1.05, bottom_r), start_radius=top_r, end_radius=bottom_r))
    return solids


def _trunk(v: Variation, radii, leg_height, centre_above_legs: float) -> tuple[float, float, float, float]:
    """Drawn trunk semi-axes rx, ry, rz (m) and its centre's height: a drawn leg height plus ``centre_above_legs`` x rz."""
    rx, ry, rz = (v(f"trunk_r{axis}", nominal) for axis, nominal in zip("xyz", radii))
    return rx, ry, rz, v("leg_height", *leg_height) + rz * centre_above_legs


def _neck_top(v: Variation, base: np.ndarray, length, tilt_deg) -> np.ndarray:
    """The top of a straight neck of drawn length rising from ``base`` towards +x at a drawn tilt above horizontal."""
    neck_len = v("neck_len", *length)
    tilt = np.radians(v("neck_tilt_deg", *tilt_deg))
    return base + neck_len * np.array([np.cos(tilt), 0.0, np.sin(tilt)])


def _side_cone(label: str, anchor: np.ndarray, side: float, start, end, start_radius: float, end_radius: float) -> RoundCone:
    """A round cone (an ear, a horn) on the left (``side`` +1) or right (-1), its ends given as offsets (m) from
    ``anchor`` on the left."""
    mirror = np.array([1.0, side, 1.0])
    return RoundCone(label, start=tuple(anchor + np.asarray(start) * mirror), end=tuple(anchor + np.asarray(end) * mirror),
                     start_radius=start_radius, end_radius=end_radius)


def _animal(name: str, v: Variation, solids: list, colours: dict, mass_kg, scale) -> Blueprint:
    """The blueprint with a drawn mass (kg) and overall scale; ``mass_kg`` and ``scale`` are (nominal, rel)."""
    return Blueprint(name, tuple(solids), mass_kg=v("mass_kg", *mass_kg), colours=colours, params=v.params, scale=v("scale", *scale))


@category(kind="animal", instances=4)
def monkey(v: Variation) -> Blueprint:
    """A sitting toy monkey (about 21 cm tall): head, face, ears, torso with a back, two arms, legs, tail."""
    trunk_rx, trunk_ry, trunk_rz = v("torso_rx", 0.045), v("torso_ry", 0.05), v("torso_rz", 0.062)
    trunk_z = trunk_rz + 0.004
    head_r = v("head_r", 0.042, 0.08)
    head_z = trunk_z + trunk_rz + head_r * 0.75
    arm_r = v("arm_r", 0.015, 0.12)
    arm_out = v("arm_out", 0.085, 0.08)
    leg_r = v("leg_r", 0.019, 0.1)
    leg_len = v("leg_len", 0.07, 0.1)
    tail_r = v("tail_r", 0.008, 0.15)
    solids = [
        Ellipsoid("belly", MONKEY_BACK, centre=(0.0, 0.0, trunk_z), radii=(trunk_rx, trunk_ry, trunk_rz)),
        Ellipsoid("head", centre=(0.005, 0.0, head_z), radii=(head_r, head_r, head_r * 0.95)),
        Ellipsoid("face", centre=(0.005 + head_r * 0.8, 0.0, head_z - head_r * 0.22), radii=(head_r * 0.42, head_r * 0.7, head_r * 0.55)),
        Ellipsoid("ear", centre=(0.0, head_r * 1.02, head_z + head_r * 0.15), radii=(0.007, 0.012, 0.015)),
        Ellipsoid("ear", centre=(0.0, -head_r * 1.02, head_z + head_r * 0.15), radii=(0.007, 0.012, 0.015)),
    ]
    shoulder_z = trunk_z + trunk_rz * 0.55
    for side, label in ((1.0, "left_arm"), (-1.0, "right_arm")):
        # shoulder -> elbow -> hand, hanging beside the torso with a finger-wide gap to it
        solids += chain(label, [(0.0, side * trunk_ry * 0.85, shoulder_z), (0.012, side * arm_out, trunk_z - 0.005),
                                (0.045, side * arm_out * 0.92, 0.03)], [arm_r * 1.1, arm_r, arm_r * 0.9])
        solids.append(Ellipsoid(label, centre=(0.052, side * arm_out * 0.9, 0.025), radii=(arm_r * 1.3, arm_r * 1.0, arm_r * 0.9)))
        # thigh forward, shin down, foot on the ground
        hip = (0.005, side * 0.03, leg_r + 0.004)
        knee = (0.005 + leg_len, side * 0.035, leg_r + 0.01)
        solids += chain("leg", [hip, knee, (0.015 + leg_len, side * 0.04, leg_r * 0.6)], [leg_r, leg_r * 0.9, leg_r * 0.6])
        solids.append(Ellipsoid("leg", centre=(0.025 + leg_len, side * 0.04, 0.011), radii=(0.024, 0.014, 0.011)))
    solids += chain("tail", [(-trunk_rx * 0.8, 0.0, 0.02), (-trunk_rx - 0.03, 0.02, tail_r + 0.002),
                             (-trunk_rx - 0.045, 0.06, tail_r + 0.002), (-trunk_rx - 0.025, 0.095, tail_r + 0.004)],
                    [tail_r * 1.2, tail_r, tail_r, tail_r * 0.9])
    brown, tan = (0.45, 0.28, 0.14, 1.0), (0.88, 0.72, 0.55, 1.0)
    return _animal("monkey", v, solids, _colours(brown, face=tan, belly=tan, ear=tan), mass_kg=(0.18, 0.15), scale=(1.0, 0.06))


@category(kind="animal", instances=3)
def horse(v: Variation) -> Blueprint:
    """A standing toy horse (about 27 cm long, 24 cm tall): trunk with a back, neck, head, ears, four legs, tail."""
    rx, ry, rz, trunk_z = _trunk(v, (0.085, 0.04, 0.045), leg_height=(0.11, 0.08), centre_above_legs=0.5)
    neck_base = np.array([rx * 0.75, 0.0, trunk_z + rz * 0.35])
    neck_top = _neck_top(v, neck_base, length=(0.075, 0.1), tilt_deg=(50.0, 0.08))
    head_len = v("head_len", 0.055, 0.1)
    head_end = neck_top + head_len * np.array([0.8, 0.0, -0.6])
    solids = [
        Ellipsoid("belly", QUADRUPED_BACK, centre=(0.0, 0.0, trunk_z), radii=(rx, ry, rz)),
        RoundCone("neck", start=tuple(neck_base), end=tuple(neck_top), start_radius=ry * 0.75, end_radius=ry * 0.5),
        RoundCone("head", start=tuple(neck_top + [0.005, 0, 0.005]), end=tuple(head_end), start_radius=ry * 0.55, end_radius=ry * 0.36),
    ]
    solids += [_side_cone("ear", neck_top, side, (-0.005, 0.012, ry * 0.45), (-0.012, 0.016, ry * 0.45 + 0.022), 0.006, 0.002)
               for side in (1.0, -1.0)]
    solids += _legs(rx * 0.68, -rx * 0.68, ry * 0.55, trunk_z, v("leg_r", 0.014, 0.1), 0.01)
    solids += chain("tail", [(-rx * 0.95, 0.0, trunk_z + rz * 0.3), (-rx - 0.025, 0.0, trunk_z - 0.02), (-rx - 0.035, 0.0, trunk_z - 0.075)],
                    [0.009, 0.008, 0.005])
    chestnut, dark = (0.55, 0.30, 0.16, 1.0), (0.18, 0.12, 0.08, 1.0)
    return _animal("horse", v, solids, _colours(chestnut, tail=dark, ear=dark), mass_kg=(0.22, 0.15), scale=(0.92, 0.05))


@category(kind="animal", instances=3)
def giraffe(v: Variation) -> Blueprint:
    """A standing toy giraffe (about 30 cm tall): long legs, a long neck, head with horns (ossicones) and ears, tail."""
    rx, ry, rz, trunk_z = _trunk(v, (0.06, 0.032, 0.038), leg_height=(0.12, 0.08), centre_above_legs=0.4)
    pitch = np.radians(-v("trunk_pitch_deg", 10.0, 0.2))  # the withers stand higher than the rump
    neck_base = np.array([rx * 0.7, 0.0, trunk_z + rz * 0.5])
    neck_top = _neck_top(v, neck_base, length=(0.155, 0.08), tilt_deg=(68.0, 0.06))
    head_end = neck_top + np.array([0.04, 0.0, -0.015])
    solids = [
        Ellipsoid("belly", QUADRUPED_BACK, centre=(0.0, 0.0, trunk_z), radii=(rx, ry, rz), rotation=tuple(map(tuple, rotation_xyz(pitch_rad=pitch)))),
        RoundCone("neck", start=tuple(neck_base), end=tuple(neck_top), start_radius=0.019, end_radius=0.011),
        RoundCone("head", start=tuple(neck_top + [0.004, 0, 0.003]), end=tuple(head_end), start_radius=0.014, end_radius=0.009),
    ]
    for side in (1.0, -1.0):
        solids += [_side_cone("horn", neck_top, side, (-0.004, 0.007, 0.01), (-0.006, 0.008, 0.03), 0.004, 0.004),
                   _side_cone("ear", neck_top, side, (-0.006, 0.012, 0.006), (-0.01, 0.03, 0.012), 0.004, 0.0025)]
    front_hip = trunk_z + 0.005
    back_hip = trunk_z - 0.005
    leg_r = v("leg_r", 0.011, 0.1)
    for x, hip in ((rx * 0.65, front_hip), (-rx * 0.65, back_hip)):
        for side in (1.0, -1.0):
            solids.append(RoundCone("leg", start=(x, side * ry * 0.5, hip), end=(x, side * ry * 0.55, 0.007), start_radius=leg_r, end_radius=0.007))
    solids += chain("tail", [(-rx * 0.95, 0.0, trunk_z + 0.01), (-rx - 0.015, 0.0, trunk_z - 0.03), (-rx - 0.02, 0.0, trunk_z - 0.07)],
                    [0.005, 0.004, 0.004])
    yellow, brown = (0.92, 0.72, 0.30, 1.0), (0.50, 0.32, 0.14, 1.0)
    return _animal("giraffe", v, solids, _colours(yellow, horn=brown, tail=brown, ear=brown), mass_kg=(0.15, 0.15), scale=(0.86, 0.05))


@category(kind="animal", instances=3)
def rhino(v: Variation) -> Blueprint:
    """A stocky toy rhino (about 27 cm long, 14 cm tall): heavy trunk, short thick legs, low head with two horns, ears, tail."""
    rx, ry, rz, trunk_z = _trunk(v, (0.09, 0.055, 0.052), leg_height=(0.05, 0.1), centre_above_legs=0.55)
    head_len = v("head_len", 0.07, 0.1)
    head_start = np.array([rx * 0.8, 0.0, trunk_z + 0.005])
    head_end = head_start + head_len * np.array([0.85, 0.0, -0.5])
    horn_len = v("horn_len", 0.05, 0.15)
    solids = [
        Ellipsoid("belly", QUADRUPED_BACK, centre=(0.0, 0.0, trunk_z), radii=(rx, ry, rz)),
        RoundCone("neck", start=(rx * 0.55, 0.0, trunk_z + 0.005), end=tuple(head_start), start_radius=rz * 0.85, end_radius=rz * 0.75),
        RoundCone("head", start=tuple(head_start), end=tuple(head_end), start_radius=rz * 0.7, end_radius=0.024),
        RoundCone("horn", start=tuple(head_end + [-0.004, 0, 0.014]), end=tuple(head_end + [0.008, 0, 0.014 + horn_len]), start_radius=0.013, end_radius=0.003),
        RoundCone("horn", start=tuple(head_end + [-0.03, 0, 0.026]), end=tuple(head_end + [-0.028, 0, 0.026 + horn_len * 0.45]), start_radius=0.01, end_radius=0.003),
    ]
    solids += [_side_cone("ear", head_start, side, (-0.005, 0.022, rz * 0.6), (-0.012, 0.03, rz * 0.6 + 0.02), 0.008, 0.004)
               for side in (1.0, -1.0)]
    solids += _legs(rx * 0.6, -rx * 0.6, ry * 0.6, trunk_z, v("leg_r", 0.022, 0.1), 0.02)
    solids += chain("tail", [(-rx * 0.95, 0.0, trunk_z + 0.01), (-rx - 0.012, 0.0, trunk_z - 0.03)], [0.006, 0.004])
    grey, ivory = (0.52, 0.52, 0.55, 1.0), (0.85, 0.82, 0.72, 1.0)
    return _animal("rhino", v, solids, _colours(grey, horn=ivory), mass_kg=(0.25, 0.12), scale=(0.95, 0.05))


@category(kind="animal", instances=3)
def dinosaur(v: Variation) -> Blueprint:
    """A toy sauropod dinosaur (about 30 cm long): trunk with a back, long neck, small head, long tail, four pillar legs."""
    rx, ry, rz, trunk_z = _trunk(v, (0.07, 0.042, 0.045), leg_height=(0.075, 0.1), centre_above_legs=0.5)
    neck_base = np.array([rx * 0.7, 0.0, trunk_z + rz * 0.2])
    neck_top = _neck_top(v, neck_base, length=(0.09, 0.1), tilt_deg=(50.0, 0.1))
    tail_len = v("tail_len", 0.085, 0.1)
    solids = [
        Ellipsoid("belly", QUADRUPED_BACK, centre=(0.0, 0.0, trunk_z), radii=(rx, ry, rz)),
        RoundCone("neck", start=tuple(neck_base), end=tuple(neck_top), start_radius=ry * 0.6, end_radius=0.011),
        Ellipsoid("head", centre=tuple(neck_top + [0.014, 0, 0.004]), radii=(0.02, 0.012, 0.012)),
    ]
    solids += _legs(rx * 0.6, -rx * 0.6, ry * 0.55, trunk_z, v("leg_r", 0.017, 0.1), 0.015)
    tail = [(-rx * 0.7, 0.0, trunk_z + 0.005), (-rx - tail_len * 0.45, 0.0, trunk_z - 0.03),
            (-rx - tail_len, 0.015, 0.02)]
    solids += chain("tail", tail, [ry * 0.6, 0.012, 0.004])
    green, pale = (0.35, 0.55, 0.30, 1.0), (0.70, 0.80, 0.55, 1.0)
    return _animal("dinosaur", v, solids, _colours(green, belly=pale), mass_kg=(0.2, 0.15), scale=(0.88, 0.05))
