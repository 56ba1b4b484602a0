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
    pixel of each (-1 outside the beams) and its range (float32, a millimetre at 10 km)."""
    local = np.asarray(local, np.float32)
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    r = np.sqrt(x * x + y * y + z * z)
    beams = _beam_table(np.asarray(altitudes_rad, np.float64))
    row = beams.rows(z / np.maximum(r, np.float32(1e-9)))
    col = np.floor(np.arctan2(y, x) * np.float32(columns / (2 * np.pi))).astype(np.int64)
    col[col < 0] += columns
    pixel = np.where(row >= 0, row * columns + np.minimum(col, columns - 1), -1)
    return pixel, r


@dataclass(frozen=True)
class _BeamTable:
    """Each beam's pixel reaches half a beam spacing either side of its elevation; the beam of a point is found on
    the sine of its elevation (z / range: no arcsine) by a table of `bins` equal steps, each step's lowest beam
    then moved up past the edges below the point (a binary search per point costs ten times as much)."""
    upper: np.ndarray   # (H,) sine of each beam's upper edge, float32
    lower: float        # sine of the lowest beam's lower edge
    first: np.ndarray   # (bins + 1,) the beam of each step's lower end
    scale: float
    climbs: int         # edges one step can hold, at most

    def rows(self, sin_elevation: np.ndarray) -> np.ndarray:
        """The beam of each sine of elevation, -1 outside the beams."""
        step = np.clip(((sin_elevation - np.float32(self.lower)) * np.float32(self.scale)).astype(np.int64), 0,
                       len(self.first) - 1)
        row = self.first[step]
        last = len(self.upper) - 1
        for _ in range(self.climbs):
            row += (sin_elevation >= self.upper[row]) & (row < last)
        return np.where((sin_elevation < self.lower) | (sin_elevation > self.upper[-1]), -1, row)


def _beam_table(altitudes_rad: np.ndarray, bins: int = 4096) -> _BeamTable:
    half = 0.5 * float(np.median(np.diff(altitudes_rad)))
    upper = np.sin(np.clip(altitudes_rad + half, -np.pi / 2, np.pi / 2)).astype(np.float32)
    lower = float(np.sin(max(altitudes_rad[0] - half, -np.pi / 2)))
    scale = bins / max(float(upper[-1]) - lower, 1e-9)
    ends = (lower + np.arange(bins + 1) / scale).astype(np.float32)
    first = np.minimum(np.searchsorted(upper, ends, side="right"), len(upper) - 1)
    edges = np.unique(upper)
    spacing = float(np.diff(edges).min()) if len(edges) > 1 else np.inf
    return _BeamTable(upper, lower, first, scale, 1 + int(np.ceil(1.0 / (scale * spacing))))


def nearest_ranges(pixel: np.ndarray, ranges: np.ndarray, rows: int, columns: int) -> np.ndarray:
    """(rows * columns,) each pixel's nearest range, inf where no point fell."""
    nearest = np.full(rows * columns, np.inf, np.float32)
    order = np.argsort(-ranges)
    order = order[pixel[order] >= 0]
    nearest[pixel[order]] = ranges[order]  # farthest first: the last written, the nearest, stays
    return nearest


class _Cells:
    """Points sorted into square columns of side `size` on XY (a float32 copy in that order): the points near a
    place are a few contiguous runs, without a pass over all of them."""

    def __init__(self, points: np.ndarray, size: float):
        self.size = size
        ij = np.floor(points[:, :2] / size).astype(np.int64)
        self.lo = ij.min(0) if len(ij) else np.zeros(2, np.int64)
        self.span = (ij.max(0) - self.lo + 1) if len(ij) else np.ones(2, np.int64)
        keys = (ij[:, 0] - self.lo[0]) * self.span[1] + (ij[:, 1] - self.lo[1])
        self.order = np.argsort(keys, kind="stable")
        self.keys = keys[self.order]
        self.points = points[self.order].astype(np.float32)

    def around(self, centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The points in the 3 x 3 cells around `centre` (all within `size` of it on XY) and their indices."""
        i, j = np.floor(centre[:2] / self.size).astype(np.int64) - self.lo
        j0, j1 = max(j - 1, 0), min(j + 1, self.span[1] - 1)
        runs = [np.searchsorted(self.keys, [ii * self.span[1] + j0, ii * self.span[1] + j1 + 1])
                for ii in range(max(i - 1, 0), min(i + 1, self.span[0] - 1) + 1) if j0 <= j1]
        if not runs:
            return np.zeros((0, 3), np.float32), np.zeros(0, np.int64)
        return (np.concatenate([self.points[a:b] for a, b in runs]),
                np.concatenate([self.order[a:b] for a, b in runs]))


def to_frame(points: np.ndarray, world_T_frame: np.ndarray) -> np.ndarray:
    """Points (N, 3) of W in the frame, float32 (a tenth of a millimetre at a kilometre). Column by column: a
    matrix product of N x 3 by 3 x 3 costs several times as much in BLAS, more with its threads on a busy machine."""
    q = np.asarray(points, np.float32) - world_T_frame[:3, 3].astype(np.float32)
    r = world_T_frame[:3, :3].astype(np.float32)
    out = np.empty_like(q)
    for j in range(3):
        out[:, j] = q[:, 0] * r[0, j] + q[:, 1] * r[1, j] + q[:, 2] * r[2, j]
    return out


@dataclass
class SeenThrough:
    """How often each map point was seen through: a frame's return on the same beam lies well beyond it, so the
    space was empty then. The map holds what stood still while it was built, a person who waited too; what
    was seen through is not the static scene. Only map points within `reach_m` of the sensor are judged: on a
    surface seen at grazing incidence the ranges within one beam spread by range^2 / distance x the beam's angle,
    which the margin (`margin_m`, or `margin_frac` of the range) covers nearby.

    `window` > 0 compares with the nearest return of the (2 window + 1)^2 pixels around the point's: the frame saw
    through the whole neighbourhood, so the edge of a thin or edge-on surface, a pixel off in a frame whose beam
    passed beside it, is not seen through."""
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
        self._cells = _Cells(self.map_points, self.reach_m)

    def add(self, points_world: np.ndarray, world_T_lidar: np.ndarray) -> None:
        """One frame: its returns (N, 3) in W and the pose (4, 4) of the frame the beams leave from."""
        self.add_local(to_frame(points_world, world_T_lidar), world_T_lidar)

    def add_local(self, points_lidar: np.ndarray, world_T_lidar: np.ndarray) -> None:
        """One frame: its returns (N, 3) in the frame the beams leave from, and that frame's pose (4, 4) in W."""
        if len(points_lidar) == 0:
            return
        cand, index = self._cells.around(world_T_lidar[:3, 3])
        local = to_frame(cand, world_T_lidar)
        near = np.einsum("ij,ij->i", local, local) < np.float32(self.reach_m ** 2)
        if not near.any():
            return
        local, index = local[near], index[near]
        rows = len(self.altitudes_rad)
        pix_f, r_f = angular_pixels(points_lidar, self.altitudes_rad, self.columns)
        around = nearest_ranges(pix_f, r_f, rows, self.columns)
        if self.window > 0:
            around = minimum_filter(around.reshape(rows, self.columns), size=2 * self.window + 1,
                                    mode=("nearest", "wrap")).ravel()
        pix_m, r_m = angular_pixels(local, self.altitudes_rad, self.columns)
        ok = np.flatnonzero(pix_m >= 0)
        margin = np.maximum(np.float32(self.margin_m), np.float32(self.margin_frac) * r_m[ok])
        seen = around[pix_m[ok]]
        beyond = np.isfinite(seen) & (seen > r_m[ok] + margin)
        self.counts[index[ok[beyond]]] += 1

    def static_points(self, min_count: int = 2) -> np.ndarray:
        """The map points seen through in fewer than `min_count` frames."""
        return self.map_points[self.counts < min_count]
