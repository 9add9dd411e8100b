"""Distractors: household objects without semantic parts (every face is "body").

Object frame: standing upright on z = 0, centred in x and y. Sizes and masses
of the real things (a soda can, a mug, a toy block ...).
"""

from __future__ import annotations

from naf_bench.objects.build import Blueprint
from naf_bench.objects.generator import Variation, category
from naf_bench.objects.shapes import Cylinder, Ellipsoid, RoundBox, RoundCone, chain


def _paint(v: Variation, rgb) -> dict:
    shade = v("shade", 1.0, 0.15)
    return {"body": (min(rgb[0] * shade, 1.0), min(rgb[1] * shade, 1.0), min(rgb[2] * shade, 1.0), 1.0)}


@category(kind="distractor", instances=2)
def box(v: Variation) -> Blueprint:
    """A small cardboard box (about 11 x 7.5 x 5.5 cm)."""
    ext = (v("x", 0.11), v("y", 0.075), v("z", 0.055))
    return Blueprint("box", (RoundBox("body", centre=(0, 0, ext[2] / 2), extents=ext, rounding=0.003),),
                     mass_kg=v("mass_kg", 0.12, 0.2), colours=_paint(v, (0.75, 0.58, 0.38)), params=v.params)


@category(kind="distractor", instances=2)
def can(v: Variation) -> Blueprint:
    """A drink can (6.6 cm across, 12 cm tall)."""
    r, h = v("radius", 0.033, 0.06), v("height", 0.12, 0.08)
    return Blueprint("can", (Cylinder("body", start=(0, 0, 0), end=(0, 0, h), radius=r, segments=20),),
                     mass_kg=v("mass_kg", 0.2, 0.2), colours=_paint(v, (0.80, 0.12, 0.12)), params=v.params)


@category(kind="distractor", instances=2)
def bottle(v: Variation) -> Blueprint:
    """A plastic bottle (about 7 cm across, 21 cm tall) with shoulder, neck and cap."""
    r, h = v("radius", 0.034, 0.08), v("body_height", 0.13, 0.08)
    solids = (
        Cylinder("body", start=(0, 0, 0), end=(0, 0, h), radius=r, segments=24),
        RoundCone("body", start=(0, 0, h - 0.01), end=(0, 0, h + 0.04), start_radius=r, end_radius=0.013),
        Cylinder("body", start=(0, 0, h + 0.03), end=(0, 0, h + 0.07), radius=0.013, segments=16),
        Cylinder("body", start=(0, 0, h + 0.065), end=(0, 0, h + 0.083), radius=0.0155, segments=16),
    )
    return Blueprint("bottle", solids, mass_kg=v("mass_kg", 0.15, 0.2), colours=_paint(v, (0.30, 0.65, 0.85)), params=v.params)


@category(kind="distractor", instances=2)
def mug(v: Variation) -> Blueprint:
    """A mug (8 cm across, 9.5 cm tall) with a hollow inside and a handle."""
    r, h = v("radius", 0.04, 0.06), v("height", 0.095, 0.06)
    wall = 0.006
    handle = chain("body", [(r - 0.005, 0, h * 0.8), (r + 0.022, 0, h * 0.74), (r + 0.027, 0, h * 0.48),
                            (r + 0.02, 0, h * 0.24), (r - 0.005, 0, h * 0.2)], [0.007] * 5)
    return Blueprint("mug", (Cylinder("body", start=(0, 0, 0), end=(0, 0, h), radius=r, segments=32), *handle),
                     cutouts=(Cylinder("body", start=(0, 0, 0.008), end=(0, 0, h + 0.01), radius=r - wall, segments=32),),
                     mass_kg=v("mass_kg", 0.3, 0.1), colours=_paint(v, (0.92, 0.90, 0.85)), params=v.params)


@category(kind="distractor", instances=2)
def ball(v: Variation) -> Blueprint:
    """A toy ball (about 7 cm across)."""
    r = v("radius", 0.034, 0.12)
    return Blueprint("ball", (Ellipsoid("body", centre=(0, 0, r), radii=(r, r, r)),),
                     mass_kg=v("mass_kg", 0.06, 0.2), colours=_paint(v, (0.95, 0.80, 0.15)), params=v.params)


@category(kind="distractor", instances=2)
def block(v: Variation) -> Blueprint:
    """A wooden toy block (a 5 cm cube with rounded edges)."""
    e = v("edge", 0.05, 0.12)
    return Blueprint("block", (RoundBox("body", centre=(0, 0, e / 2), extents=(e, e, e), rounding=0.004),),
                     mass_kg=v("mass_kg", 0.07, 0.2), colours=_paint(v, (0.25, 0.55, 0.30)), params=v.params)


@category(kind="distractor", instances=2)
def cone(v: Variation) -> Blueprint:
    """A toy traffic cone (12 cm tall) on a square foot."""
    h = v("height", 0.12, 0.1)
    solids = (
        RoundBox("body", centre=(0, 0, 0.006), extents=(0.085, 0.085, 0.012), rounding=0.002),
        RoundCone("body", start=(0, 0, 0.012), end=(0, 0, h), start_radius=0.035, end_radius=0.006),
    )
    return Blueprint("cone", solids, mass_kg=v("mass_kg", 0.08, 0.2), colours=_paint(v, (0.98, 0.45, 0.10)), params=v.params)
