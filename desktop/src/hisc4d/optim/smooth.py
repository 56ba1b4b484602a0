"""The smoothness terms L_smt (paper Sec. 3.3.1); k is the number of frames of the window."""

from __future__ import annotations

import torch


def translation_smoothness(trans: torch.Tensor) -> torch.Tensor:
    """L_trans = 1/(k-2) sum_{i=1}^{k-2} ||T_{i+2} - 2 T_{i+1} + T_i||_2^2

    T_i (k, 3): the global translation of frame i; the pelvis's acceleration (per frame^2)."""
    acc = trans[2:] - 2 * trans[1:-1] + trans[:-2]
    return acc.square().sum(-1).mean()


def rotation_smoothness(rotation: torch.Tensor) -> torch.Tensor:
    """L_rot = 1/(k-1) sum_{i=1}^{k-1} ||R_{i+1} - R_i||_2^2

    R_i (k, 3, 3): the global (pelvis) rotation of frame i. The paper writes R as axis-angle; the difference is
    taken here between rotation matrices, halved (1/2 ||dR||_F^2 = 2 (1 - cos a) ~ a^2 for a turn by a), so that an
    axis-angle vector flipping at 180 degrees is not a jump."""
    diff = rotation[1:] - rotation[:-1]
    return 0.5 * diff.square().sum((-1, -2)).mean()


def pose_smoothness(body_pose: torch.Tensor) -> torch.Tensor:
    """L_pose = 1/(k-1) sum_{i=1}^{k-1} ||theta_{i+1} - theta_i||_2^2

    theta_i (k, 69): the axis-angle rotations of the 23 joints relative to their parents (angular velocity)."""
    return (body_pose[1:] - body_pose[:-1]).square().sum(-1).mean()


def joint_smoothness(joints: torch.Tensor) -> torch.Tensor:
    """L_jts = 1/(k-2) sum_{i=1}^{k-2} ||J(M_{i+2}) - 2 J(M_{i+1}) + J(M_i)||_2^2

    J(M_i) (23, 3): the joints of frame i relative to the pelvis (world axes), from joints (k, 24, 3); the norm is
    taken over all 23 x 3 values (the acceleration of every pelvis-relative joint)."""
    rel = joints[:, 1:] - joints[:, :1]
    acc = rel[2:] - 2 * rel[1:-1] + rel[:-2]
    return acc.square().sum((-1, -2)).mean()
