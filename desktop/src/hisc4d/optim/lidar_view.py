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
QUERY_WORKERS = 2  # threads of a k-d tree query (this machine has two cores)


def visible_at_lidar_resolution(vertices: np.ndarray, normals: np.ndarray, world_T_lidar: np.ndarray,
                                columns: int, rows: int, vfov_deg: float) -> list[np.ndarray]:
    """Per frame, the indices of the visible vertices, one per sensor cell (nearest first).

    vertices, normals (k, V, 3) world; world_T_lidar (k, 4, 4) the sensor pose (x forward, z its spin axis)."""
    k, v = vertices.shape[:2]
    rot, pos = world_T_lidar[:, :3, :3], world_T_lidar[:, :3, 3]
    to_sensor = vertices - pos[:, None]
    f_k, vert_k = np.nonzero((normals * to_sensor).sum(-1) < 0)  # facing the sensor: about half
    local = np.einsum("pj,pji->pi", to_sensor[f_k, vert_k], rot[f_k])  # R^T x
    r = np.sqrt((local * local).sum(-1))
    el = np.arcsin(np.clip(local[:, 2] / np.maximum(r, 1e-9), -1, 1))
    half = np.radians(vfov_deg) / 2
    in_view = np.abs(el) <= half + 1e-9
    f_k, vert_k, local, r, el = f_k[in_view], vert_k[in_view], local[in_view], r[in_view], el[in_view]
    az = np.arctan2(local[:, 1], local[:, 0])
    row = np.round((el + half) / (2 * half) * (rows - 1)).astype(np.int64)
    col = np.round(az / (2 * np.pi) * columns).astype(np.int64) % columns
    key_k = (f_k * rows + row) * columns + col
    # by cell, nearest first: one sort of the cell key with the range's bits below it (a positive float's bits
    # order as the float does)
    order = np.argsort((key_k << 32) | r.astype(np.float32).view(np.int32).astype(np.int64))
    first = np.r_[True, key_k[order][1:] != key_k[order][:-1]]
    chosen = order[first]
    frames, verts = f_k[chosen], vert_k[chosen]
    split = np.searchsorted(frames, np.arange(1, k))
    return np.split(verts, split)


def visible_from_the_sensor(vertices: np.ndarray, world_T_lidar: np.ndarray, beam_altitudes_deg: np.ndarray,
                            columns: int, frames: np.ndarray) -> list[np.ndarray]:
    """Per frame, the indices of the vertices the LiDAR sees (paper Fig. 4): Hidden Point Removal from the sensor,
    the beams' field of view, one vertex per range-image pixel (`hisc4d.metrics.scene.visible_vertices`, the set
    CD_v2p measures); only in the frames `frames` ((k,) bool: those with points), none elsewhere. The z-buffer of
    `visible_at_lidar_resolution` lets hidden vertices through within 1-2 m, where the body's vertices lie farther
    apart than the beams' cells and a hidden vertex rarely shares a cell with one in front of it."""
    from hisc4d.metrics.scene import visible_vertices

    out = []
    for v, pose, wanted in zip(vertices, world_T_lidar, frames):
        if not wanted:
            out.append(np.zeros(0, np.int64))
            continue
        inverse = np.linalg.inv(pose)
        out.append(visible_vertices(v @ inverse[:3, :3].T + inverse[:3, 3], beam_altitudes_deg, columns))
    return out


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


class FrameTree:
    """One k-d tree over the valid target points (k, m, 3) of every frame, frames laid side by side so that a query
    finds only its own frame's points; built once where the targets stay (the human points of a window)."""

    def __init__(self, target: torch.Tensor, target_mask: torch.Tensor):
        self.k, self.m = target.shape[:2]
        self.device = target.device
        self.shift = (np.arange(self.k) * FRAME_SPACING_M)[:, None]
        t = target.detach().cpu().double().numpy().copy()
        t[..., 0] += self.shift
        tm = target_mask.cpu().numpy()
        self.has_targets = tm.any(1)
        self.flat = np.flatnonzero(tm.reshape(-1))
        self.tree = cKDTree(t.reshape(-1, 3)[self.flat], balanced_tree=False) if self.flat.size else None

    def nearest(self, query: torch.Tensor, query_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The index (k, n) of the nearest target of each valid query point (k, n, 3) in the same frame, and the
        mask of the queries that have one (their frame has targets)."""
        q = query.detach().cpu().double().numpy().copy()
        q[..., 0] += self.shift
        qm = query_mask.cpu().numpy() & self.has_targets[:, None]
        out = np.zeros(query.shape[:2], np.int64)
        if self.tree is not None and qm.any():
            _, idx = self.tree.query(q[qm], workers=QUERY_WORKERS)
            out[qm] = self.flat[idx] % self.m
        return torch.as_tensor(out, device=self.device), torch.as_tensor(qm, device=self.device)


def nearest_in_frame(query: torch.Tensor, query_mask: torch.Tensor, target: torch.Tensor,
                     target_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """For each valid query point (k, n, 3), the index (k, n) of the nearest valid target point (k, m, 3) of the
    same frame, and the mask of the queries that have one (their frame has targets)."""
    return FrameTree(target, target_mask).nearest(query, query_mask)
