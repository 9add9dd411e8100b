"""Settings of the torch hand model: query points, self-penetration keypoints, pose energy."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HandConfig:
    """The differentiable Shadow Hand used by the grasp optimiser (paper Eq. 6-7, SparseDFF's sampling)."""

    n_query_points: int = 500
    """Query points sampled on the hand surface in the canonical (all joints 0) pose."""
    distal_weight: float = 4.0
    """Sampling density factor of the fingertip (distal) links relative to the palm (SparseDFF)."""
    middle_weight: float = 3.2
    """Sampling density factor of the middle phalanges relative to the palm (SparseDFF)."""
    query_point_seed: int = 0
    """Seed of the query-point sampler (the same seed gives the same points)."""
    surface_oversample: int = 20
    """Dense candidates per query point before farthest-point thinning (even coverage)."""
    spen_threshold_m: float = 0.02
    """E_spen counts keypoint pairs on different links closer than this (m)."""
    keypoint_spacing_m: float = 0.015
    """Spacing of the self-penetration keypoints along each capsule axis and over each box's mid-plane (m)."""
    pose_margin_fraction: float = 0.01
    """E_pose is zero while every joint stays this fraction of its range away from its limits (dimensionless)."""
