"""The static scene, to remove from each LiDAR frame what does not move.

A return is the scene when a map point lies near it: within `tolerance_m`, or, farther from the sensor, within
`beams` beam spacings at its range. The map is a sampled cloud whose points on a far surface lie a beam spacing
apart (16 cm at 26 m for 1,024 columns), and a pose error of a fraction of a degree moves a far return by as
much: a fixed tolerance lets far walls through as "moving" clusters of person size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hisc4d.slam.keyframes import voxel_keys


@dataclass
class StaticMap:
    keys: np.ndarray      # sorted voxel keys of the map, dilated by one voxel: the fast test near the sensor
    voxel: float
    tree: cKDTree         # the map's points
    angular_step_rad: float
    beams: float = 3.0
    tolerance_m: float = 0.1

    @classmethod
    def of_points(cls, map_points: np.ndarray, voxel: float = 0.05, angular_step_rad: float = 2 * np.pi / 1024,
                  beams: float = 3.0, tolerance_m: float = 0.1) -> "StaticMap":
        """angular_step_rad: the sensor's angle between neighbouring returns (2 pi / columns)."""
        pts = np.asarray(map_points, np.float64)
        base = np.unique(np.floor(pts / voxel).astype(np.int64), axis=0)
        steps = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)
        cells = (base[:, None] + steps[None]).reshape(-1, 3)
        keys = voxel_keys((cells + 0.5) * voxel, voxel)
        return cls(np.unique(keys), voxel, cKDTree(pts), angular_step_rad, beams, tolerance_m)

    def dynamic(self, points: np.ndarray, sensor_position: np.ndarray) -> np.ndarray:
        """Mask of the points (N, 3) in W that no map point explains, seen from `sensor_position` (3,)."""
        pts = np.asarray(points, np.float64)
        k = voxel_keys(pts, self.voxel)
        i = np.clip(np.searchsorted(self.keys, k), 0, len(self.keys) - 1)
        out = self.keys[i] != k  # within a voxel or two of a map point: the scene, no search needed
        rest = np.flatnonzero(out)
        if len(rest):
            reach = np.maximum(self.tolerance_m,
                               self.beams * self.angular_step_rad * np.linalg.norm(pts[rest] - sensor_position, axis=1))
            d, _ = self.tree.query(pts[rest], distance_upper_bound=float(reach.max()))
            out[rest[d <= reach]] = False
        return out


def _angular_pixels(local: np.ndarray, altitudes_rad: np.ndarray, columns: int) -> tuple[np.ndarray, np.ndarray]:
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


@dataclass
class SeenThrough:
    """How often each map point was seen through: a frame's return on the same beam lies well beyond it, so the
    space was empty then. The map holds what stood still while it was built, a person who waited too; what
    was seen through is not the static scene. Only map points within `reach_m` of the sensor are judged: on a
    surface seen at grazing incidence the ranges within one beam spread by range^2 / distance x the beam's angle,
    which the margin (`margin_m`, or `margin_frac` of the range) covers nearby."""
    map_points: np.ndarray
    altitudes_rad: np.ndarray   # the beams' elevations, ascending
    columns: int
    reach_m: float = 10.0
    margin_m: float = 0.5
    margin_frac: float = 0.1

    def __post_init__(self):
        self.map_points = np.asarray(self.map_points, np.float64)
        self.counts = np.zeros(len(self.map_points), np.int32)

    def add(self, points_world: np.ndarray, world_T_lidar: np.ndarray) -> None:
        """One frame: its returns (N, 3) in W and the sensor's pose (4, 4) they are seen from."""
        near = np.flatnonzero(np.sum((self.map_points - world_T_lidar[:3, 3]) ** 2, axis=1) < self.reach_m ** 2)
        if len(near) == 0 or len(points_world) == 0:
            return
        inv = np.linalg.inv(world_T_lidar)
        pix_f, r_f = _angular_pixels(np.asarray(points_world) @ inv[:3, :3].T + inv[:3, 3], self.altitudes_rad,
                                     self.columns)
        nearest = np.full(len(self.altitudes_rad) * self.columns, np.inf)
        order = np.argsort(-r_f)
        order = order[pix_f[order] >= 0]
        nearest[pix_f[order]] = r_f[order]  # farthest first: the last written, the nearest, stays
        pix_m, r_m = _angular_pixels(self.map_points[near] @ inv[:3, :3].T + inv[:3, 3], self.altitudes_rad,
                                     self.columns)
        ok = pix_m >= 0
        beyond = np.zeros(len(near), bool)
        seen = nearest[pix_m[ok]]
        beyond[ok] = np.isfinite(seen) & (seen > r_m[ok] + np.maximum(self.margin_m, self.margin_frac * r_m[ok]))
        self.counts[near[beyond]] += 1

    def static_points(self, min_count: int = 2) -> np.ndarray:
        """The map points seen through in fewer than `min_count` frames."""
        return self.map_points[self.counts < min_count]
