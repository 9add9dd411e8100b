"""pytorch-kinematics chains built from a compiled MuJoCo model.

pytorch-kinematics 0.10.0's ``build_chain_from_mjcf`` fails on current MuJoCo
(``KeyError: np.int32(3)``): its joint-type map is keyed by ``mjtJoint`` enum
members, which no longer compare equal to the integers ``MjModel`` returns.
This adapter walks the model itself with an int-keyed map and builds the same
:class:`pytorch_kinematics.Chain` from the library's own Frame/Link/Joint
classes (nothing in site-packages is patched). It also starts the chain at any
body with an identity root, so link poses come out relative to that body.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytorch_kinematics as pk
import torch
import pytorch_kinematics.transforms as tf
from pytorch_kinematics import frame as pk_frame

from naf_bench.errors import NafBenchError

_JOINT_TYPES = {int(mujoco.mjtJoint.mjJNT_HINGE): "revolute", int(mujoco.mjtJoint.mjJNT_SLIDE): "prismatic"}


def _offset(pos, quat) -> tf.Transform3d:
    return tf.Transform3d(rot=np.asarray(quat, dtype=np.float64).copy(), pos=np.asarray(pos, dtype=np.float64).copy(), dtype=torch.float64)


def _add_children(model: mujoco.MjModel, parent: pk_frame.Frame, body_id: int, children: dict[int, list[int]]) -> None:
    for child_id in children.get(body_id, []):
        body = model.body(child_id)
        n_joints = int(model.body_jntnum[child_id])
        if n_joints > 1:
            raise NafBenchError(f"body {body.name!r} has {n_joints} joints; the chain supports one per body")
        if n_joints == 1:
            j = int(model.body_jntadr[child_id])
            jtype = int(model.jnt_type[j])
            if jtype not in _JOINT_TYPES:
                raise NafBenchError(f"joint {model.joint(j).name!r} has unsupported type {jtype}; allowed: hinge, slide")
            if np.any(model.jnt_pos[j] != 0):
                # pytorch-kinematics rotates about the joint frame's origin only
                raise NafBenchError(f"joint {model.joint(j).name!r} is not at its body's origin")
            joint = pk_frame.Joint(
                model.joint(j).name,
                offset=None,
                axis=model.jnt_axis[j].copy(),
                joint_type=_JOINT_TYPES[jtype],
                limits=(float(model.jnt_range[j, 0]), float(model.jnt_range[j, 1])),
                dtype=torch.float64,
            )
        else:
            joint = pk_frame.Joint(body.name + "_fixed_joint", dtype=torch.float64)
        link = pk_frame.Link(body.name, offset=_offset(model.body_pos[child_id], model.body_quat[child_id]))
        child = pk_frame.Frame(name=body.name, link=link, joint=joint)
        parent.children = parent.children + [child]
        _add_children(model, child, child_id, children)


def chain_from_model(model: mujoco.MjModel, root_body: str) -> pk.Chain:
    """A float64 pytorch-kinematics chain of the subtree of ``root_body`` (root frame = that body, identity).

    Frames are the bodies of the subtree (sites are left out); joints keep the
    model's names, axes and ranges.
    """
    root_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, root_body)
    if root_id < 0:
        raise NafBenchError(f"model has no body {root_body!r}")
    children: dict[int, list[int]] = {}
    for b in range(1, model.nbody):
        children.setdefault(int(model.body_parentid[b]), []).append(b)
    root = pk_frame.Frame(
        name=root_body,
        link=pk_frame.Link(root_body, offset=_offset([0, 0, 0], [1, 0, 0, 0])),
        joint=pk_frame.Joint(dtype=torch.float64),
    )
    _add_children(model, root, root_id, children)
    return pk.Chain(root, dtype=torch.float64)
