"""Scan Context (Kim & Kim, IROS 2018), written from the paper: a place descriptor of a gravity-levelled scan.

The ground plane around the sensor is cut into `rings` x `sectors` bins of a polar grid out to `max_radius_m`;
each bin keeps the greatest point height (relative to the sensor, lifted by `height_offset_m` so that empty bins,
0, stay below every real one). Places are looked up by the ring key (each ring's mean: invariant to heading) in a
k-d tree, then compared by the column-shifted descriptor distance, whose best shift also gives the relative yaw.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class ScanContextParams:
    rings: int = 20
    sectors: int = 60
    max_radius_m: float = 40.0
    height_offset_m: float = 2.5
    candidates: int = 10        # ring-key neighbours compared by the full distance
    exclude_recent_s: float = 20.0  # a loop joins places visited this long apart, at least
    threshold: float = 0.2      # accept a pair below this distance
    # with the keyframes' odometry positions, a pair farther apart than this plus `offset_per_m` of the path walked
    # between them is no candidate: a repetitive building has look-alike places tens of metres apart
    max_offset_m: float = 3.0
    offset_per_m: float = 0.05


def descriptor(points: np.ndarray, p: ScanContextParams = ScanContextParams()) -> np.ndarray:
    """(rings, sectors) max-height grid of points (N, 3) in a levelled frame centred on the sensor."""
    r = np.hypot(points[:, 0], points[:, 1])
    keep = (r < p.max_radius_m) & (r > 0)
    r, pts = r[keep], points[keep]
    ring = np.minimum((r / p.max_radius_m * p.rings).astype(np.int64), p.rings - 1)
    azimuth = np.mod(np.arctan2(pts[:, 1], pts[:, 0]), 2 * np.pi)
    sector = np.minimum((azimuth / (2 * np.pi) * p.sectors).astype(np.int64), p.sectors - 1)
    height = np.maximum(pts[:, 2] + p.height_offset_m, 0.0)
    grid = np.zeros(p.rings * p.sectors)
    np.maximum.at(grid, ring * p.sectors + sector, height)
    return grid.reshape(p.rings, p.sectors)


def ring_key(desc: np.ndarray) -> np.ndarray:
    """Each ring's mean over its sectors: a heading-invariant summary for the candidate search."""
    return desc.mean(axis=1)


def sector_key(desc: np.ndarray) -> np.ndarray:
    return desc.mean(axis=0)


def distance(query: np.ndarray, candidate: np.ndarray) -> tuple[float, int]:
    """Kim & Kim's distance, min over column shifts k of 1 - mean cosine of the non-empty column pairs of query
    and candidate rolled by k; returns (distance, k). The query's heading is the candidate's plus
    k * 360 / sectors degrees."""
    sectors = query.shape[1]
    roll = (np.arange(sectors)[None, :] + np.arange(sectors)[:, None]) % sectors  # [k, s]: column s rolled by -k
    dots = np.einsum("rs,rks->ks", query, candidate[:, roll])
    norms = np.linalg.norm(query, axis=0)[None, :] * np.linalg.norm(candidate, axis=0)[roll]
    valid = norms > 0
    cos = np.where(valid, dots / np.where(valid, norms, 1.0), 0.0)
    count = valid.sum(axis=1)
    d = np.where(count > 0, 1.0 - cos.sum(axis=1) / np.maximum(count, 1), 1.0)
    k = int(np.argmin(d))
    return float(d[k]), k


@dataclass
class LoopCandidate:
    query: int
    match: int
    distance: float
    yaw_rad: float  # heading of query minus heading of match


def loop_candidates(descs: np.ndarray, times: np.ndarray, p: ScanContextParams = ScanContextParams(),
                    positions: np.ndarray | None = None) -> list[LoopCandidate]:
    """For each keyframe, its best earlier place at least `exclude_recent_s` before it, where the distance is
    below the threshold. descs (N, rings, sectors), times (N,); positions (N, 3), the odometry's, when given
    keep out places farther than the drift since then could explain."""
    n = len(descs)
    if n < 2:
        return []
    if positions is not None:
        path = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))]
    keys = np.stack([ring_key(d) for d in descs])
    tree = cKDTree(keys)
    out = []
    for q in range(n):
        older = np.flatnonzero(times < times[q] - p.exclude_recent_s)
        if len(older) == 0:
            continue
        k = min(n, p.candidates + n - len(older))
        _, idx = tree.query(keys[q], k=k)
        idx = [int(i) for i in np.atleast_1d(idx) if i < n and times[i] < times[q] - p.exclude_recent_s]
        idx = idx[: p.candidates]
        if positions is not None:
            idx = [m for m in idx if np.linalg.norm(positions[q] - positions[m])
                   <= p.max_offset_m + p.offset_per_m * (path[q] - path[m])]
        best = None
        for m in idx:
            d, shift = distance(descs[q], descs[m])
            if best is None or d < best.distance:
                best = LoopCandidate(q, m, d, shift * 2 * np.pi / descs.shape[2])
        if best is not None and best.distance < p.threshold:
            out.append(best)
    return out
