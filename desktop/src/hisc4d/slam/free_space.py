"""Free space seen by the LiDAR: a point that a frame saw *through* (that frame's return on the same beam lies well
beyond it) was empty space then, so it is not the static scene.

Points are put on the sensor's angular grid (a row a beam, 2 pi / columns a column) in the frame whose origin the
beams leave from and whose Z is the spin axis; each pixel holds the frame's nearest return. The tracker takes the
seen-through points out of the map it subtracts from each frame (`hisc4d.track.background`); the map drops them
before its mesh (`hisc4d.slam.mapping`): a person who stood still while the map was built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter


def angular_pixels(local: np.ndarray, altitudes_rad: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 3) in the sensor's frame on its angular grid (the nearest beam, 2 pi / columns a column): the
    pixel of each (-1 outside the beams) and its range."""
    r = np.linalg.norm(local, axis=1)
    elevation = np.arcsin(np.clip(local[:, 2] / np.maximum(r, 1e-9), -1.0, 1.0))
    half = 0.5 * float(np.median(np.diff(altitudes_rad)))
    row = np.clip(np.searchsorted(altitudes_rad, elevation - half), 0, len(altitudes_rad) - 1)
    col = np.floor((np.arctan2(local[:, 1], local[:, 0]) % (2 * np.pi)) / (2 * np.pi) * columns).astype(np.int64)
    pixel = row * columns + col % columns
    outside = (elevation < altitudes_rad[0] - half) | (elevation > altitudes_rad[-1] + half)
    pixel[outside] = -1
    return pixel, r


def nearest_ranges(pixel: np.ndarray, ranges: np.ndarray, rows: int, columns: int) -> np.ndarray:
    """(rows * columns,) each pixel's nearest range, inf where no point fell."""
    nearest = np.full(rows * columns, np.inf)
    order = np.argsort(-ranges)
    order = order[pixel[order] >= 0]
    nearest[pixel[order]] = ranges[order]  # farthest first: the last written, the nearest, stays
    return nearest


class _Cells:
    """Points sorted into square columns of side `size` on XY: the points near a place without a full scan."""

    def __init__(self, points: np.ndarray, size: float):
        self.size = size
        ij = np.floor(points[:, :2] / size).astype(np.int64)
        self.lo = ij.min(0) if len(ij) else np.zeros(2, np.int64)
        self.span = (ij.max(0) - self.lo + 1) if len(ij) else np.ones(2, np.int64)
        keys = (ij[:, 0] - self.lo[0]) * self.span[1] + (ij[:, 1] - self.lo[1])
        self.order = np.argsort(keys, kind="stable")
        self.keys = keys[self.order]

    def around(self, centre: np.ndarray) -> np.ndarray:
        """Indices of the points in the 3 x 3 cells around `centre` (all within `size` of it on XY)."""
        i, j = np.floor(centre[:2] / self.size).astype(np.int64) - self.lo
        j0, j1 = max(j - 1, 0), min(j + 1, self.span[1] - 1)
        parts = []
        for ii in range(max(i - 1, 0), min(i + 1, self.span[0] - 1) + 1):
            if j0 <= j1:
                a, b = np.searchsorted(self.keys, [ii * self.span[1] + j0, ii * self.span[1] + j1 + 1])
                parts.append(self.order[a:b])
        return np.concatenate(parts) if parts else np.zeros(0, np.int64)


@dataclass
class SeenThrough:
    """How often each map point was seen through: a frame's return on the same beam lies well beyond it, so the
    space was empty then. The map holds what stood still while it was built, a person who waited too; what
    was seen through is not the static scene. Only map points within `reach_m` of the sensor are judged: on a
    surface seen at grazing incidence the ranges within one beam spread by range^2 / distance x the beam's angle,
    which the margin (`margin_m`, or `margin_frac` of the range) covers nearby.

    `window` > 0 compares with the nearest return of the (2 window + 1)^2 pixels around the point's: the frame saw
    through the whole neighbourhood, so the edge of a thin or edge-on surface, a pixel off in a frame whose beam
    passed beside it, is not seen through. `hits` counts the frames whose return in the point's pixel lies within
    the margin of it (they saw it there)."""
    map_points: np.ndarray
    altitudes_rad: np.ndarray   # the beams' elevations, ascending
    columns: int
    reach_m: float = 10.0
    margin_m: float = 0.5
    margin_frac: float = 0.1
    window: int = 0

    def __post_init__(self):
        self.map_points = np.asarray(self.map_points, np.float64)
        self.counts = np.zeros(len(self.map_points), np.int32)
        self.hits = np.zeros(len(self.map_points), np.int32)
        self._cells = _Cells(self.map_points, self.reach_m)

    def add(self, points_world: np.ndarray, world_T_lidar: np.ndarray) -> None:
        """One frame: its returns (N, 3) in W and the pose (4, 4) of the frame the beams leave from."""
        cand = self._cells.around(world_T_lidar[:3, 3])
        near = cand[np.sum((self.map_points[cand] - world_T_lidar[:3, 3]) ** 2, axis=1) < self.reach_m ** 2]
        if len(near) == 0 or len(points_world) == 0:
            return
        rows = len(self.altitudes_rad)
        inv = np.linalg.inv(world_T_lidar)
        pix_f, r_f = angular_pixels(np.asarray(points_world) @ inv[:3, :3].T + inv[:3, 3], self.altitudes_rad,
                                    self.columns)
        nearest = nearest_ranges(pix_f, r_f, rows, self.columns)
        around = nearest
        if self.window > 0:
            around = minimum_filter(nearest.reshape(rows, self.columns), size=2 * self.window + 1,
                                    mode=("nearest", "wrap")).ravel()
        pix_m, r_m = angular_pixels(self.map_points[near] @ inv[:3, :3].T + inv[:3, 3], self.altitudes_rad,
                                    self.columns)
        ok = np.flatnonzero(pix_m >= 0)
        margin = np.maximum(self.margin_m, self.margin_frac * r_m[ok])
        seen = around[pix_m[ok]]
        beyond = np.isfinite(seen) & (seen > r_m[ok] + margin)
        self.counts[near[ok[beyond]]] += 1
        self.hits[near[ok[np.abs(nearest[pix_m[ok]] - r_m[ok]) <= margin]]] += 1

    def static_points(self, min_count: int = 2) -> np.ndarray:
        """The map points seen through in fewer than `min_count` frames."""
        return self.map_points[self.counts < min_count]
