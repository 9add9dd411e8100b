"""The hand's shapes in link frames, read from the compiled MuJoCo model of the hand alone.

Links are :data:`~naf_bench.hand.constants.HAND_LINKS` (palm first). The
wrist and forearm are rigid with the palm once the wrist is locked, so their
geoms belong to the palm link here. Two kinds of shape:

- visual meshes (the STL surfaces MuJoCo renders), where query points are sampled;
- collision primitives (capsules, boxes, cylinders, spheres), whose signed
  distance E_pen uses. The MJCF's collision geoms are already capsules and
  boxes, except the forearm's convex mesh, a near-cylinder about the forearm
  axis, which becomes nested bottom-aligned cylinders (a stepped cylinder
  following its taper). The thumb's 1 mm placeholder boxes are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from naf_bench.errors import NafBenchError
from naf_bench.hand.constants import HAND_LINKS, HAND_ROOT_BODY

_PLACEHOLDER_SIZE_M = 0.002
_STEP_FRACTIONS = (0.75, 0.875, 1.0)


@dataclass(frozen=True)
class LinkMesh:
    """One visual mesh in its link's frame (m)."""

    link: int
    vertices: np.ndarray
    faces: np.ndarray
    name: str


@dataclass(frozen=True)
class Primitives:
    """Collision primitives in link frames (m); one row per primitive, grouped by kind."""

    capsule_link: np.ndarray
    capsule_a: np.ndarray
    """(Nc, 3) segment start."""
    capsule_b: np.ndarray
    """(Nc, 3) segment end."""
    capsule_radius: np.ndarray
    box_link: np.ndarray
    box_rot: np.ndarray
    """(Nb, 3, 3) box axes (columns) in the link frame."""
    box_centre: np.ndarray
    box_half: np.ndarray
    cylinder_link: np.ndarray
    cylinder_rot: np.ndarray
    """(Ny, 3, 3) cylinder frame (axis = third column) in the link frame."""
    cylinder_centre: np.ndarray
    cylinder_radius: np.ndarray
    cylinder_half_height: np.ndarray
    sphere_link: np.ndarray
    sphere_centre: np.ndarray
    sphere_radius: np.ndarray
    names: tuple[str, ...] = field(default=())
    """Source geom of each primitive: capsules, then boxes, cylinders, spheres."""


@dataclass(frozen=True)
class HandGeometry:
    """Links, their tree, visual meshes and collision primitives of the hand (palm frame at the root)."""

    link_names: tuple[str, ...]
    link_parent: tuple[int, ...]
    """Index of each link's parent link (-1 for the palm)."""
    meshes: tuple[LinkMesh, ...]
    primitives: Primitives
    collision_parent: tuple[int, ...]
    """Nearest ancestor link that has collision geometry (-1 for the palm): adjacency for E_spen."""


def _quat_mat(quat) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64))
    return mat.reshape(3, 3)


def _body_in_palm(model: mujoco.MjModel, data: mujoco.MjData, body: int) -> tuple[np.ndarray, np.ndarray]:
    palm = model.body(HAND_ROOT_BODY).id
    r_p = data.xmat[palm].reshape(3, 3)
    return r_p.T @ data.xmat[body].reshape(3, 3), r_p.T @ (data.xpos[body] - data.xpos[palm])


def build_hand_geometry(model: mujoco.MjModel) -> HandGeometry:
    """Geometry of the hand from a compiled hand-alone model (:func:`naf_bench.hand.mjcf.hand_spec`), wrist locked."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # qpos0: every finger joint at 0 (the canonical pose)
    body_ids = {}
    for name in HAND_LINKS:
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if b < 0:
            raise NafBenchError(f"hand model has no body {name!r}")
        body_ids[name] = b
    link_of_body = {b: k for k, b in enumerate(body_ids.values())}
    palm = body_ids[HAND_ROOT_BODY]
    # bodies between the hand mount and the palm are rigid with the palm (wrist locked)
    palm_rigid = set()
    k = palm
    while k > 0:
        palm_rigid.add(int(k))
        k = int(model.body_parentid[k])
    for b in palm_rigid - {palm}:
        if model.body_jntnum[b] != 0:
            raise NafBenchError(f"body {model.body(b).name!r} above the palm has a joint: lock the wrist first")

    def link_frame(b: int) -> tuple[int, np.ndarray, np.ndarray]:
        """Link index and the body's pose in that link's frame."""
        if b in link_of_body:
            return link_of_body[b], np.eye(3), np.zeros(3)
        rot, pos = _body_in_palm(model, data, b)
        return link_of_body[palm], rot, pos

    parents = []
    for name in HAND_LINKS:
        b = body_ids[name]
        parents.append(-1 if b == palm else link_of_body[int(model.body_parentid[b])])

    meshes: list[LinkMesh] = []
    caps, boxes, cyls, sphs = [], [], [], []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b not in link_of_body and b not in palm_rigid:
            continue
        link, r_bl, p_bl = link_frame(b)
        r_g = r_bl @ _quat_mat(model.geom_quat[g])
        p_g = r_bl @ model.geom_pos[g] + p_bl
        gtype = int(model.geom_type[g])
        size = model.geom_size[g]
        name = model.geom(g).name
        collides = model.geom_contype[g] != 0 or model.geom_conaffinity[g] != 0
        if gtype == mujoco.mjtGeom.mjGEOM_MESH and not collides:
            if b not in link_of_body:
                continue  # forearm and wrist meshes: no query points there
            mesh = int(model.geom_dataid[g])
            v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
            f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
            verts = model.mesh_vert[v0 : v0 + nv].astype(np.float64) @ r_g.T + p_g
            meshes.append(LinkMesh(link, verts, model.mesh_face[f0 : f0 + nf].astype(np.int64).copy(), name))
            continue
        if not collides:
            continue
        if gtype != mujoco.mjtGeom.mjGEOM_MESH and float(np.max(size[: {2: 1, 3: 2, 5: 2, 6: 3}.get(gtype, 3)])) < _PLACEHOLDER_SIZE_M:
            continue  # the thumb's 1 mm placeholder boxes
        if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = r_g[:, 2] * size[1]
            caps.append((link, p_g - axis, p_g + axis, size[0], name))
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append((link, r_g, p_g, size[:3].copy(), name))
        elif gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
            cyls.append((link, r_g, p_g, size[0], size[1], name))
        elif gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
            sphs.append((link, p_g, size[0], name))
        elif gtype == mujoco.mjtGeom.mjGEOM_MESH:
            cyls.extend(_stepped_cylinders(model, g, link, r_bl, p_bl, r_g, p_g, name))
        else:
            raise NafBenchError(f"hand collision geom {name!r} has unsupported type {gtype}")

    def arr(rows, k, shape):
        return np.array([r[k] for r in rows], dtype=np.float64).reshape(shape)

    prims = Primitives(
        capsule_link=np.array([c[0] for c in caps], dtype=np.int64),
        capsule_a=arr(caps, 1, (-1, 3)),
        capsule_b=arr(caps, 2, (-1, 3)),
        capsule_radius=arr(caps, 3, (-1,)),
        box_link=np.array([c[0] for c in boxes], dtype=np.int64),
        box_rot=arr(boxes, 1, (-1, 3, 3)),
        box_centre=arr(boxes, 2, (-1, 3)),
        box_half=arr(boxes, 3, (-1, 3)),
        cylinder_link=np.array([c[0] for c in cyls], dtype=np.int64),
        cylinder_rot=arr(cyls, 1, (-1, 3, 3)),
        cylinder_centre=arr(cyls, 2, (-1, 3)),
        cylinder_radius=arr(cyls, 3, (-1,)),
        cylinder_half_height=arr(cyls, 4, (-1,)),
        sphere_link=np.array([c[0] for c in sphs], dtype=np.int64),
        sphere_centre=arr(sphs, 1, (-1, 3)),
        sphere_radius=arr(sphs, 2, (-1,)),
        names=tuple(c[-1] for c in caps) + tuple(c[-1] for c in boxes) + tuple(c[-1] for c in cyls) + tuple(c[-1] for c in sphs),
    )
    has_collision = set(prims.capsule_link.tolist()) | set(prims.box_link.tolist()) | set(prims.cylinder_link.tolist()) | set(prims.sphere_link.tolist())
    collision_parent = []
    for k in range(len(HAND_LINKS)):
        p = parents[k]
        while p >= 0 and p not in has_collision:
            p = parents[p]
        collision_parent.append(p)
    return HandGeometry(tuple(HAND_LINKS), tuple(parents), tuple(meshes), prims, tuple(collision_parent))


def _stepped_cylinders(model, g, link, r_bl, p_bl, r_g, p_g, name):
    """Nested cylinders about the geom's body z axis, all starting at the mesh's bottom, each as wide as
    the mesh within its height band: their union is a stepped cylinder that follows the mesh's taper."""
    mesh = int(model.geom_dataid[g])
    v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    verts_link = model.mesh_vert[v0 : v0 + nv].astype(np.float64) @ r_g.T + p_g
    # work in the body frame: its z is the forearm axis
    verts = (verts_link - p_bl) @ r_bl
    centre_xy = (verts[:, :2].min(axis=0) + verts[:, :2].max(axis=0)) / 2
    radial = np.linalg.norm(verts[:, :2] - centre_xy, axis=1)
    z_lo, z_hi = float(verts[:, 2].min()), float(verts[:, 2].max())
    out = []
    previous = z_lo
    for k, frac in enumerate(_STEP_FRACTIONS):
        top = z_lo + frac * (z_hi - z_lo)
        band = (verts[:, 2] >= previous - 1e-9) & (verts[:, 2] <= top + 1e-9) if k else (verts[:, 2] <= top + 1e-9)
        radius = float(radial[band].max())
        centre_body = np.array([centre_xy[0], centre_xy[1], (z_lo + top) / 2])
        out.append((link, r_bl.copy(), r_bl @ centre_body + p_bl, radius, (top - z_lo) / 2, f"{name}#{k}"))
        previous = top
    return out
