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

from hisc4d.slam.free_space import SeenThrough  # noqa: F401  (the tracker's seen-through map points)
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

