"""Tools: nail hammer, Thor hammer, rubber mallet (3D-printed toy tools, as in the paper).

Object frame of every tool: lying flat on z = 0, the handle along the x axis
with its free end at -x and the head at +x, the head across y. Parts:
"handle", "hammer_head" and, on the nail hammer, "claw" (at +y; its striking
face is at -y). Lengths 28-31 cm; masses of printed plastic (a few hundred g).
"""

from __future__ import annotations

from naf_bench.objects.build import Blueprint
from naf_bench.objects.generator import Variation, category
from naf_bench.objects.shapes import Cylinder, Ellipsoid, RoundBox, RoundCone, chain

_HANDLE = (0.55, 0.36, 0.20, 1.0)
_STEEL = (0.62, 0.64, 0.68, 1.0)


def _handle(v: Variation, length, grip_r, taper: float) -> RoundCone:
    """The handle along -x from its free end to the head at the origin, narrowing by ``taper`` towards the head;
    ``length`` and ``grip_r`` (m) are (nominal, rel)."""
    handle_len, radius = v("handle_len", *length), v("grip_r", *grip_r)
    return RoundCone("handle", start=(-handle_len, 0.0, 0.0), end=(0.0, 0.0, 0.0), start_radius=radius, end_radius=radius * taper)


def _tool(name: str, v: Variation, solids: list, colours: dict, mass_kg: float) -> Blueprint:
    """The blueprint with a drawn mass (``mass_kg`` nominal, +-12%) and overall scale (+-5%)."""
    return Blueprint(name, tuple(solids), mass_kg=v("mass_kg", mass_kg, 0.12), colours=colours, params=v.params, scale=v("scale", 1.0, 0.05))


@category(kind="tool", instances=3)
def nail_hammer(v: Variation) -> Blueprint:
    """A claw hammer (about 30 cm): a slim handle, a steel head with a round striking face at -y and a split claw at +y."""
    handle = _handle(v, length=(0.26, 0.06), grip_r=(0.0145, 0.08), taper=0.75)
    head_r = v("head_r", 0.013, 0.08)
    claw_len = v("claw_len", 0.055, 0.1)
    solids = [
        handle,
        RoundBox("hammer_head", centre=(0.012, 0.0, 0.0), extents=(0.03, 0.03, 2 * head_r), rounding=0.004),
        Cylinder("hammer_head", start=(0.012, -0.012, 0.0), end=(0.012, -0.047, 0.0), radius=head_r, segments=24),
        Cylinder("hammer_head", start=(0.012, -0.046, 0.0), end=(0.012, -0.058, 0.0), radius=head_r * 1.12, segments=24),
    ]
    for side in (1.0, -1.0):
        solids += chain("claw", [(0.012, 0.012, side * 0.005), (0.008, 0.012 + claw_len * 0.55, side * 0.006),
                                 (-0.006, 0.012 + claw_len, side * 0.007)], [head_r * 0.75, head_r * 0.5, 0.0025])
    return _tool("nail_hammer", v, solids, {"handle": _HANDLE, "hammer_head": _STEEL, "claw": _STEEL}, mass_kg=0.3)


@category(kind="tool", instances=3)
def thor_hammer(v: Variation) -> Blueprint:
    """A Thor hammer (about 29 cm): a short thick handle with a pommel and a large rounded block head."""
    handle = _handle(v, length=(0.17, 0.08), grip_r=(0.019, 0.08), taper=0.9)
    head = (v("head_x", 0.10, 0.08), v("head_y", 0.15, 0.08), v("head_z", 0.085, 0.08))
    free_end_x, grip_r = handle.start[0], handle.start_radius
    solids = [
        handle,
        Ellipsoid("handle", centre=(free_end_x - 0.004, 0.0, 0.0), radii=(0.014, grip_r * 1.35, grip_r * 1.35)),  # the pommel
        RoundBox("hammer_head", centre=(head[0] / 2 - 0.002, 0.0, 0.0), extents=head, rounding=0.01),
    ]
    return _tool("thor_hammer", v, solids, {"handle": (0.40, 0.25, 0.15, 1.0), "hammer_head": (0.55, 0.57, 0.62, 1.0)}, mass_kg=0.38)


@category(kind="tool", instances=3)
def rubber_mallet(v: Variation) -> Blueprint:
    """A rubber mallet (about 29 cm): a long slim handle and a cylindrical rubber head across it."""
    handle = _handle(v, length=(0.215, 0.06), grip_r=(0.014, 0.08), taper=0.8)
    head_r, head_len = v("head_r", 0.034, 0.08), v("head_len", 0.12, 0.08)
    head = Cylinder("hammer_head", start=(head_r, -head_len / 2, 0.0), end=(head_r, head_len / 2, 0.0), radius=head_r, segments=28)
    return _tool("rubber_mallet", v, [handle, head], {"handle": (0.85, 0.75, 0.45, 1.0), "hammer_head": (0.12, 0.12, 0.13, 1.0)}, mass_kg=0.3)
