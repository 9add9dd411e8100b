"""The batched, differentiable Shadow Hand: parameters -> link poses, query points, keypoints.

Parameters of one hand, a vector of 31 (paper appendix, SparseDFF):

    [0:3]   translation: world position of the hand root (palm body origin), m
    [3:9]   rotation, 6D (Zhou et al. 2019): the first two columns of the palm's
            world rotation matrix, concatenated; any 6 numbers with independent
            columns map to a rotation by Gram-Schmidt
    [9:31]  22 raw joint parameters r, order HAND_JOINTS; the joint angle is
            q = lower + (upper - lower) * sigmoid(r), always inside the limits

The hand root is :data:`~naf_bench.hand.constants.HAND_ROOT_BODY` (the palm):
MuJoCo's pose of that body equals (translation, rotation) here, which is what
the arm IK is asked to reach. Its -y axis is the palm normal, +z the fingers,
+x the thumb side. Forward kinematics is pytorch-kinematics on a chain built
from the same MuJoCo model (:mod:`naf_bench.hand.kinematics`); the wrist joints
are locked (removed) at ``wrist_lock_rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from naf_bench.errors import NafBenchError
from naf_bench.hand.config import HandConfig
from naf_bench.hand.constants import HAND_JOINTS, HAND_LINKS, HAND_ROOT_BODY
from naf_bench.hand.geometry import HandGeometry, build_hand_geometry
from naf_bench.hand.kinematics import chain_from_model
from naf_bench.hand.mjcf import hand_spec
from naf_bench.hand.surface import keypoints, sample_query_points, spen_pair_mask

N_PARAMS = 31
"""Length of one hand's parameter vector: 3 translation + 6 rotation + 22 raw joints."""


def rotation_6d_to_matrix(r6: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3): Gram-Schmidt on the two 3-vectors, which become the first two columns."""
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = a1 / torch.linalg.vector_norm(a1, dim=-1, keepdim=True).clamp_min(1e-12)
    a2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2 / torch.linalg.vector_norm(a2, dim=-1, keepdim=True).clamp_min(1e-12)
    b3 = torch.linalg.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def matrix_to_rotation_6d(rot: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 6): the first two columns."""
    return torch.cat([rot[..., :, 0], rot[..., :, 1]], dim=-1)


@dataclass
class HandState:
    """One forward pass of a batch of B hands (world frame, m)."""

    link_rot: torch.Tensor
    """(B, L, 3, 3) world rotation of each link (order HAND_LINKS)."""
    link_pos: torch.Tensor
    """(B, L, 3) world position of each link origin."""
    joints: torch.Tensor
    """(B, 22) joint angles (rad), order HAND_JOINTS."""
    raw_joints: torch.Tensor
    """(B, 22) the raw (pre-sigmoid) joint parameters."""

    @property
    def root_rot(self) -> torch.Tensor:
        return self.link_rot[:, 0]

    @property
    def root_pos(self) -> torch.Tensor:
        return self.link_pos[:, 0]


class HandModel:
    """The hand for optimisation: FK, 500 surface query points, keypoints and collision primitives.

    Everything is built once from the MuJoCo model; the query points are
    sampled with ``rng`` (default: ``numpy.random.default_rng(cfg.query_point_seed)``),
    so two models built alike have identical points.
    """

    def __init__(
        self,
        cfg: HandConfig = HandConfig(),
        wrist_lock_rad: tuple[float, float] = (0.0, 0.0),
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
        rng: np.random.Generator | None = None,
    ):
        self.cfg = cfg
        self.dtype = dtype
        self.device = torch.device(device)
        model = hand_spec(wrist_lock_rad).compile()
        self.geometry: HandGeometry = build_hand_geometry(model)
        self.chain = chain_from_model(model, HAND_ROOT_BODY).to(dtype=dtype, device=self.device)
        if tuple(self.chain.get_joint_parameter_names()) != HAND_JOINTS:
            raise NafBenchError("hand chain joint order differs from HAND_JOINTS")
        self._link_frames = torch.as_tensor(self.chain.get_frame_indices(*HAND_LINKS), device=self.device)
        lo, hi = self.chain.get_joint_limits()
        self.lower = torch.tensor(lo, dtype=dtype, device=self.device)
        self.upper = torch.tensor(hi, dtype=dtype, device=self.device)

        rng = np.random.default_rng(cfg.query_point_seed) if rng is None else rng
        q_local, q_link = sample_query_points(self.geometry, cfg, rng)
        self.query_local = self._t(q_local)
        self.query_link = torch.as_tensor(q_link, device=self.device)
        k_local, k_link = keypoints(self.geometry, cfg.keypoint_spacing_m)
        self.keypoint_local = self._t(k_local)
        self.keypoint_link = torch.as_tensor(k_link, device=self.device)
        self.spen_mask = torch.as_tensor(spen_pair_mask(self.geometry, k_link), device=self.device)
        p = self.geometry.primitives
        self.prims = {name: (torch.as_tensor(v, device=self.device) if v.dtype == np.int64 else self._t(v)) for name, v in vars(p).items() if isinstance(v, np.ndarray)}

    def _t(self, array) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array), dtype=self.dtype, device=self.device)

    # -- parameters ----------------------------------------------------------------

    @property
    def joint_names(self) -> tuple[str, ...]:
        return HAND_JOINTS

    def joint_values(self, raw: torch.Tensor) -> torch.Tensor:
        """Joint angles (rad) inside the limits from raw parameters: lower + (upper - lower) sigmoid(raw)."""
        return self.lower + (self.upper - self.lower) * torch.sigmoid(raw)

    def raw_from_joint_values(self, joints: torch.Tensor, margin: float | None = None) -> torch.Tensor:
        """Inverse of :meth:`joint_values`. Angles are first clamped ``margin`` of their range inside the
        limits (default ``cfg.pose_margin_fraction``, the soft limits of E_pose, where it is still zero)."""
        margin = self.cfg.pose_margin_fraction if margin is None else margin
        frac = ((joints - self.lower) / (self.upper - self.lower)).clamp(margin, 1 - margin)
        return torch.logit(frac)

    def pack(self, translation, rotation, joints) -> torch.Tensor:
        """(B, 31) parameters from a root position (B, 3), rotation matrix (B, 3, 3) and joint angles (B, 22)."""
        translation = torch.as_tensor(translation, dtype=self.dtype, device=self.device).reshape(-1, 3)
        rotation = torch.as_tensor(rotation, dtype=self.dtype, device=self.device).reshape(-1, 3, 3)
        joints = torch.as_tensor(joints, dtype=self.dtype, device=self.device).reshape(-1, len(HAND_JOINTS))
        return torch.cat([translation, matrix_to_rotation_6d(rotation), self.raw_from_joint_values(joints)], dim=-1)

    def unpack(self, params: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Root position (B, 3), rotation matrix (B, 3, 3) and joint angles (B, 22) of (B, 31) parameters."""
        params = self._check(params)
        return params[:, 0:3], rotation_6d_to_matrix(params[:, 3:9]), self.joint_values(params[:, 9:])

    def _check(self, params: torch.Tensor) -> torch.Tensor:
        if not isinstance(params, torch.Tensor) or params.ndim != 2 or params.shape[1] != N_PARAMS:
            shape = tuple(params.shape) if isinstance(params, torch.Tensor) else type(params).__name__
            raise NafBenchError(f"hand parameters must be a (B, {N_PARAMS}) tensor (3 translation + 6 rotation + 22 joints), got {shape}")
        return params

    # -- kinematics ------------------------------------------------------------------

    def forward(self, params: torch.Tensor) -> HandState:
        """World poses of every link for (B, 31) parameters."""
        translation, rotation, joints = self.unpack(params)
        local = self.chain.forward_kinematics_tensor(joints, analytical_grad=False)[self._link_frames]  # (L, B, 4, 4), palm frame
        local_rot = local[..., :3, :3].transpose(0, 1)  # (B, L, 3, 3)
        local_pos = local[..., :3, 3].transpose(0, 1)  # (B, L, 3)
        link_rot = rotation[:, None] @ local_rot
        link_pos = (rotation[:, None] @ local_pos[..., None])[..., 0] + translation[:, None]
        return HandState(link_rot, link_pos, joints, params[:, 9:])

    def points_on_links(self, state: HandState, local: torch.Tensor, link: torch.Tensor) -> torch.Tensor:
        """World positions (B, P, 3) of points given in link frames (P, 3) on links ``link`` (P,)."""
        rot = state.link_rot.index_select(1, link)  # (B, P, 3, 3)
        # multiply-and-sum beats thousands of tiny batched matmuls on the CPU
        return (rot * local[None, :, None, :]).sum(-1) + state.link_pos.index_select(1, link)

    def query_points(self, state: HandState) -> torch.Tensor:
        """(B, Q, 3) world positions of the surface query points."""
        return self.points_on_links(state, self.query_local, self.query_link)

    def keypoints(self, state: HandState) -> torch.Tensor:
        """(B, K, 3) world positions of the self-penetration keypoints."""
        return self.points_on_links(state, self.keypoint_local, self.keypoint_link)


def hand_model_for(cfg, dtype: torch.dtype = torch.float32, device: str | torch.device = "cpu") -> HandModel:
    """The hand model matching a :class:`~naf_bench.config.BenchConfig`: ``cfg.hand`` and the robot's wrist lock.

    Build it this way so the optimised hand and the executed one (locked at
    ``cfg.robot.wrist_lock_*``) have the same forearm geometry.
    """
    return HandModel(cfg.hand, (cfg.robot.wrist_lock_wrj1_rad, cfg.robot.wrist_lock_wrj0_rad), dtype=dtype, device=device)
