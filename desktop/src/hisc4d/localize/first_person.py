"""The first person's global localisation from the head-mounted LiDAR (paper Sec. 3.2, eqs. 3-7)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def pelvis_from_lidar(lidar_positions: np.ndarray, head_rotations: np.ndarray, head_to_lidar: np.ndarray,
                      pelvis_minus_head: np.ndarray) -> np.ndarray:
    """Paper eq. 3: T_pelvis = T_ph + T_hl + T_lidar, with T_ph = J_pelvis - J_head (eq. 4) and the LiDAR-to-head
    offset T_hl = R_H(theta) t_hl (eq. 5); t_hl = -head_to_lidar, the LiDAR's position in the head joint's frame.
    lidar_positions (F, 3), head_rotations (F, 3, 3), pelvis_minus_head (F, 3); returns (F, 3)."""
    t_hl = np.einsum("fab,b->fa", head_rotations, -np.asarray(head_to_lidar, float))
    return pelvis_minus_head + t_hl + lidar_positions


def head_to_lidar_at_start(lidar_positions: np.ndarray, head_positions: np.ndarray,
                           head_rotations: np.ndarray) -> np.ndarray:
    """Paper eq. 5 at the first frames: t_hl = R_H(theta_0)^T (T_hl)_0, averaged over the frames given (the wearer
    stands in A-pose). Returned as the LiDAR's position in the head frame, R_H^T (T_lidar - J_head)."""
    d = lidar_positions - head_positions
    return np.einsum("fba,fb->fa", head_rotations, d).mean(axis=0)


def procrustes_yaw(source: np.ndarray, target: np.ndarray) -> float:
    """Paper eq. 7 restricted to a turn about gravity (W's Z): the yaw of the rotation Omega minimising
    ||Omega T^W - T_pelvis||_F over the horizontal components: the 2-D orthogonal Procrustes problem among
    rotations, whose solution is atan2(sum a x b, sum a . b) (the SVD's, without its reflection case). Radians."""
    a, b = np.asarray(source, float)[:, :2], np.asarray(target, float)[:, :2]
    return float(np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a * b)))


def yaw_matrix(yaw_rad: float) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("z", yaw_rad).as_matrix()
    return out
