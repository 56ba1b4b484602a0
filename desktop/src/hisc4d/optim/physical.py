"""The physical terms L_phy (paper Sec. 3.3.4): LiDAR-to-head, vertices-to-points, points-to-mesh."""

from __future__ import annotations

import torch

EPS = 1e-12


def lidar_head(lidar_position: torch.Tensor, head_rotation: torch.Tensor, head_joint: torch.Tensor,
               lidar_to_head: torch.Tensor) -> torch.Tensor:
    """L_l2h = 1/k sum_{i=1}^{k} ||(T_lidar)_i + (T_hl)_i - J_head(V_i)||_2,  (T_hl)_i = R_H(theta_i) t_hl

    T_lidar (k, 3) the LiDAR's position, R_H (k, 3, 3) the head joint's world rotation from the body's kinematic
    chain, t_hl (3,) the constant LiDAR-to-head vector in the head frame, J_head (k, 3) the head joint. For the
    LiDAR's wearer only."""
    offset = torch.einsum("kij,j->ki", head_rotation, lidar_to_head)
    return torch.sqrt((lidar_position + offset - head_joint).square().sum(-1) + EPS).mean()


def _frame_mean(per_point: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over each frame's valid points, then over the frames that have any."""
    count = mask.sum(-1)
    per_frame = (per_point * mask).sum(-1) / count.clamp(min=1)
    frames = (count > 0).sum().clamp(min=1)
    return per_frame.sum() / frames


def vertices_to_points(visible: torch.Tensor, visible_mask: torch.Tensor, nearest_point: torch.Tensor) -> torch.Tensor:
    """L_v2p = 1/k sum_{i=1}^{k} sum_{p' in P'_i} 1/|P'_i| min_{p in P_i} ||p - p'||_2^2

    P'_i (visible (k, N, 3), mask (k, N)): the body's vertices seen from the LiDAR, resampled at its angular
    resolution; P_i the human points; nearest_point (k, N, 3) the p in P_i nearest each p' (found by a k-d tree
    outside autograd: the minimum's gradient is that of the nearest pair). One-sided: points on what the person
    holds do not pull the body."""
    return _frame_mean((visible - nearest_point).square().sum(-1), visible_mask)


def points_to_mesh(points: torch.Tensor, points_mask: torch.Tensor, nearest_vertex: torch.Tensor,
                   threshold: float = 0.15) -> torch.Tensor:
    """L_p2m = 1/k sum_{i=1}^{k} sum_{p in P_i} 1/|P_i| min(min_{v in M_i} ||p - v||_2^2, 0.15)

    P_i (points (k, M, 3), mask (k, M)) the human points, nearest_vertex (k, M, 3) the nearest body vertex to
    each; squared distances above the threshold (m^2) count as the threshold, so far points (a ball, loose
    clothes) have no pull."""
    d2 = (points - nearest_vertex).square().sum(-1)
    return _frame_mean(torch.clamp(d2, max=threshold), points_mask)
