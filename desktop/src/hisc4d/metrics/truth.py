"""Errors against ground truth (simulated captures): ATE of the LiDAR trajectory, global MPJPE and per-vertex error,
sync error."""

from __future__ import annotations

import numpy as np

from hisc4d.sync.clock import ClockModel, sync_error_s


def align_rigid(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising sum ||R s_i + t - t_i||^2 (Kabsch/Umeyama without scale)."""
    s = np.asarray(source, np.float64)
    t = np.asarray(target, np.float64)
    ms, mt = s.mean(0), t.mean(0)
    u, _, vt = np.linalg.svd((t - mt).T @ (s - ms))
    d = np.sign(np.linalg.det(u @ vt))
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    return r, mt - r @ ms


def ate(estimate: np.ndarray, truth: np.ndarray, align: bool = True) -> float:
    """Absolute trajectory error: sqrt(mean_i ||R p_i + t - q_i||^2) over positions at the same times, (R, t) the
    rigid alignment of the estimate onto the truth (identity when align is False). Metres."""
    p = np.asarray(estimate, np.float64)
    q = np.asarray(truth, np.float64)
    if align:
        r, t = align_rigid(p, q)
        p = p @ r.T + t
    return float(np.sqrt(np.mean(np.sum((p - q) ** 2, axis=1))))


def mpjpe(joints: np.ndarray, truth: np.ndarray) -> float:
    """Global MPJPE: mean over frames and joints of ||J - J_true||_2, in the world frame, nothing aligned. Metres."""
    return float(np.mean(np.linalg.norm(np.asarray(joints, float) - np.asarray(truth, float), axis=-1)))


def per_vertex_error(vertices: np.ndarray, truth: np.ndarray) -> float:
    """Per-vertex error: mean over frames and vertices of ||V - V_true||_2, world frame. Metres."""
    return float(np.mean(np.linalg.norm(np.asarray(vertices, float) - np.asarray(truth, float), axis=-1)))


def sync_error(estimate: ClockModel, truth: ClockModel, mocap_times_s: np.ndarray) -> float:
    """Sync error: max |(a + b m) - (a_true + b_true m)| over the mocap times m of the capture (at its first or
    last frame, the error being linear in m). Seconds."""
    return sync_error_s(estimate, truth, mocap_times_s)
