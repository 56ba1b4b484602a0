"""A performer's 100 Hz motion resampled at the LiDAR frame times: SLERP of every joint's rotation, linear
interpolation of positions, between the two real frames around each time (dropped frames leave no fake samples)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.capture.performer import PerformerMotion
from hisc4d.mocap.bvh import POSITIONS, ROTATIONS, Bvh
from hisc4d.sync.clock import ClockModel

MAX_GAP_S = 0.1  # a LiDAR frame between mocap frames farther apart than this is marked invalid


@dataclass
class ResampledMotion:
    lidar_time_s: np.ndarray  # (F,)
    mocap_time_s: np.ndarray  # (F,)
    gap_s: np.ndarray         # (F,) time between the two mocap frames interpolated (0.01 s without drops)
    valid: np.ndarray         # (F,) inside the mocap's time span and across no gap longer than MAX_GAP_S
    bvh: Bvh                  # the channels at the LiDAR frame times


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (..., 4) with weights w (...) in [0, 1]."""
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where((dot < 0)[..., None], -q1, q1)  # the shorter way round
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-8
    s0 = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / np.where(small, 1.0, sin))
    s1 = np.where(small, w, np.sin(w * theta) / np.where(small, 1.0, sin))
    q = s0[..., None] * q0 + s1[..., None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def resample(motion: PerformerMotion, clock: ClockModel, lidar_times_s: np.ndarray,
             max_gap_s: float = MAX_GAP_S) -> ResampledMotion:
    bvh = motion.bvh
    t_l = np.asarray(lidar_times_s, np.float64)
    m = clock.to_mocap(t_l)
    src = motion.mocap_time_s
    i1 = np.clip(np.searchsorted(src, m), 1, len(src) - 1)
    i0 = i1 - 1
    gap = src[i1] - src[i0]
    w = np.clip((m - src[i0]) / np.where(gap > 0, gap, 1.0), 0.0, 1.0)
    valid = (m >= src[0]) & (m <= src[-1]) & (gap <= max_gap_s + 1e-9)
    out = np.empty((len(t_l), bvh.motion.shape[1]))
    start = 0
    for j in bvh.joints:
        n = len(j.channels)
        cols = bvh.motion[:, start:start + n]
        pos = [k for k, c in enumerate(j.channels) if c in POSITIONS]
        rot = [k for k, c in enumerate(j.channels) if c in ROTATIONS]
        for k in pos:
            out[:, start + k] = (1 - w) * cols[i0, k] + w * cols[i1, k]
        if rot:
            order = j.rotation_order
            q = Rotation.from_euler(order, cols[:, rot], degrees=True).as_quat()
            qi = slerp(q[i0], q[i1], w)
            out[:, [start + k for k in rot]] = Rotation.from_quat(qi).as_euler(order, degrees=True)
        start += n
    dt = float(np.median(np.diff(t_l))) if len(t_l) > 1 else bvh.frame_time
    return ResampledMotion(t_l, m, gap, valid, Bvh(bvh.joints, dt, out, f"{bvh.path} (at LiDAR frames)"))
