"""What the LiDAR sees of a body, and the human points packed per frame, for L_v2p and L_p2m.

Visible vertices: those facing the sensor, in its field of view, and nearest to it within their cell of the
sensor's angular grid (columns in azimuth, rows over the vertical field of view): a z-buffer at the LiDAR's
resolution, which both removes hidden vertices and resamples the rest to the density the sensor would see.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

FRAME_SPACING_M = 1000.0  # frames laid side by side so that one k-d tree serves a whole window


def visible_at_lidar_resolution(vertices: np.ndarray, normals: np.ndarray, world_T_lidar: np.ndarray,
                                columns: int, rows: int, vfov_deg: float) -> list[np.ndarray]:
    """Per frame, the indices of the visible vertices, one per sensor cell (nearest first).

    vertices, normals (k, V, 3) world; world_T_lidar (k, 4, 4) the sensor pose (x forward, z its spin axis)."""
    k, v = vertices.shape[:2]
    rot, pos = world_T_lidar[:, :3, :3], world_T_lidar[:, :3, 3]
    to_sensor = vertices - pos[:, None]
    facing = np.einsum("kvi,kvi->kv", normals, -to_sensor) > 0
    local = np.einsum("kji,kvj->kvi", rot, to_sensor)
    r = np.linalg.norm(local, axis=-1)
    el = np.arcsin(np.clip(local[..., 2] / np.maximum(r, 1e-9), -1, 1))
    az = np.arctan2(local[..., 1], local[..., 0])
    half = np.radians(vfov_deg) / 2
    row = np.round((el + half) / (2 * half) * (rows - 1)).astype(np.int64)
    col = np.round(az / (2 * np.pi) * columns).astype(np.int64) % columns
    keep = facing & (np.abs(el) <= half + 1e-9)
    frame = np.broadcast_to(np.arange(k)[:, None], (k, v))
    key = (frame * rows + row) * columns + col
    f_k, key_k, r_k = frame[keep], key[keep], r[keep]
    vert_k = np.broadcast_to(np.arange(v)[None], (k, v))[keep]
    order = np.lexsort((r_k, key_k))
    first = np.r_[True, key_k[order][1:] != key_k[order][:-1]]
    chosen = order[first]
    frames, verts = f_k[chosen], vert_k[chosen]
    split = np.searchsorted(frames, np.arange(1, k))
    return np.split(verts, split)


def pack(per_frame: list[np.ndarray], cap: int, rng: np.random.Generator, width: int | None = None) \
        -> tuple[np.ndarray, np.ndarray]:
    """Lists of per-frame rows -> (k, n, ...) padded array and (k, n) mask, at most `cap` rows per frame (a random
    subset where more)."""
    picked = [a if len(a) <= cap else a[np.sort(rng.choice(len(a), cap, replace=False))] for a in per_frame]
    n = max([len(a) for a in picked] + [1])
    tail = picked[0].shape[1:] if width is None else (width,)
    first = next((a for a in picked if len(a)), np.zeros((0,) + tail))
    out = np.zeros((len(picked), n) + tail, first.dtype)
    mask = np.zeros((len(picked), n), bool)
    for i, a in enumerate(picked):
        out[i, : len(a)] = a
        mask[i, : len(a)] = True
    return out, mask


def nearest_in_frame(query: torch.Tensor, query_mask: torch.Tensor, target: torch.Tensor,
                     target_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For each valid query point (k, n, 3), the index (k, n) of the nearest valid target point (k, m, 3) of the
    same frame, and the mask of the queries that have one (their frame has targets)."""
    k, m = target.shape[:2]
    shift = (np.arange(k) * FRAME_SPACING_M)[:, None]
    q = query.detach().cpu().double().numpy().copy()
    t = target.detach().cpu().double().numpy().copy()
    q[..., 0] += shift
    t[..., 0] += shift
    tm = target_mask.cpu().numpy()
    qm = query_mask.cpu().numpy() & tm.any(1)[:, None]
    out = np.zeros(query.shape[:2], np.int64)
    flat = np.flatnonzero(tm.reshape(-1))
    if flat.size and qm.any():
        _, idx = cKDTree(t.reshape(-1, 3)[flat]).query(q[qm])
        out[qm] = flat[idx] % m
    return torch.as_tensor(out, device=query.device), torch.as_tensor(qm, device=query.device)
