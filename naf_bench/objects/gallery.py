"""Pictures of objects: each part in its vocabulary colour, rendered by MuJoCo offscreen (MUJOCO_GL=egl)."""

from __future__ import annotations

import mujoco
import numpy as np

from naf_bench.objects.model import ObjectModel
from naf_bench.objects.parts import PART_NAMES, part_id


PART_COLOURS: dict[str, tuple[float, float, float]] = {
    "none": (0.0, 0.0, 0.0), "body": (0.62, 0.62, 0.62), "head": (0.55, 0.30, 0.85), "face": (0.98, 0.85, 0.20),
    "neck": (0.15, 0.80, 0.85), "back": (0.90, 0.15, 0.15), "belly": (0.55, 0.85, 0.40), "torso": (0.60, 0.60, 0.20),
    "left_arm": (1.00, 0.55, 0.10), "right_arm": (0.15, 0.35, 0.95), "leg": (0.95, 0.45, 0.75), "tail": (0.45, 0.30, 0.15),
    "horn": (0.20, 0.20, 0.20), "ear": (0.10, 0.55, 0.45), "handle": (0.15, 0.35, 0.95), "hammer_head": (0.90, 0.15, 0.15),
    "claw": (1.00, 0.55, 0.10), "support": (0.80, 0.70, 0.50),
}
"""Gallery colour of each vocabulary part (the same part looks the same on every object)."""


def part_colour(label: str) -> tuple[float, float, float, float]:
    """RGBA gallery colour of a part; parts appended to the vocabulary later get a grey."""
    part_id(label)  # unknown names raise
    return (*PART_COLOURS.get(label, (0.5, 0.5, 0.5)), 1.0)


def render_object(model: ObjectModel, width: int = 320, height: int = 260, azimuth_deg: float = 225.0,
                  elevation_deg: float = -25.0, colour_by: str = "part") -> np.ndarray:
    """RGB image (H, W, 3) of ``model`` standing on a floor, coloured by part (``"part"``) or paint (``"paint"``).

    ``azimuth_deg`` is MuJoCo's free-camera azimuth (0 looks along +x).
    """
    if colour_by not in ("part", "paint"):
        raise ValueError(f"colour_by must be 'part' or 'paint', got {colour_by!r}")
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = width
    spec.visual.global_.offheight = height
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    wb = spec.worldbody
    wb.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], rgba=[0.93, 0.93, 0.93, 1])
    wb.add_light(pos=[0.3, -0.3, 1.0], dir=[-0.3, 0.3, -1.0], diffuse=[0.5, 0.5, 0.5], castshadow=False)
    for k, part in enumerate(model.parts):
        mesh = spec.add_mesh(name=f"part{k}")
        mesh.uservert = np.asarray(part.vertices, dtype=np.float64).reshape(-1).tolist()
        mesh.userface = np.asarray(part.faces, dtype=np.int32).reshape(-1).tolist()
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        rgba = part_colour(part.label) if colour_by == "part" else part.rgba
        wb.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name, rgba=list(rgba), contype=0, conaffinity=0)
    mj_model = spec.compile()
    data = mujoco.MjData(mj_model)
    mujoco.mj_forward(mj_model, data)
    verts = model.vertices
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (lo + hi) / 2
    cam.distance = float(np.linalg.norm(hi - lo)) * 1.25
    cam.azimuth = azimuth_deg
    cam.elevation = elevation_deg
    with mujoco.Renderer(mj_model, height, width) as renderer:
        renderer.update_scene(data, camera=cam)
        return renderer.render().copy()


def gallery_png(models: list[ObjectModel], columns: int = 5, title: str = "") -> bytes:
    """PNG bytes: each object from two sides, parts in vocabulary colours, with a legend of the parts."""
    from naf_bench.viz import figure_png_bytes, pyplot

    plt = pyplot()
    rows = int(np.ceil(len(models) / columns))
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 1.75 * rows + 0.9), dpi=100, squeeze=False)
    used: list[str] = []
    for ax in axes.ravel():
        ax.axis("off")
    for ax, model in zip(axes.ravel(), models):
        front = render_object(model, azimuth_deg=235.0)
        back = render_object(model, azimuth_deg=55.0)
        ax.imshow(np.concatenate([front, back], axis=1))
        size = np.ptp(model.vertices, axis=0) * 100
        ax.set_title(f"{model.name}  {size[0]:.0f}x{size[1]:.0f}x{size[2]:.0f} cm, {model.mass_kg * 1000:.0f} g", fontsize=8)
        used += [lab for lab in model.part_labels if lab not in used]
    handles = [plt.Rectangle((0, 0), 1, 1, color=part_colour(lab)[:3]) for lab in PART_NAMES if lab in used]
    fig.legend(handles, [lab for lab in PART_NAMES if lab in used], loc="lower center", ncol=min(len(handles), 9), fontsize=9, frameon=False)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return figure_png_bytes(fig)
