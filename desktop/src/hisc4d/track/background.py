"""The static scene as a set of occupied voxels, to remove from each LiDAR frame what does not move."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hisc4d.slam.keyframes import voxel_keys


@dataclass
class StaticMap:
    keys: np.ndarray  # sorted voxel keys of the map, dilated by one voxel
    voxel: float

    @classmethod
    def of_points(cls, map_points: np.ndarray, voxel: float = 0.1) -> "StaticMap":
        """Voxels holding a map point and their 26 neighbours (a frame's points of a wall fall within one voxel of
        the map's even where the map's points are a voxel grid of their own)."""
        base = np.unique(np.floor(np.asarray(map_points) / voxel).astype(np.int64), axis=0)
        steps = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)
        cells = (base[:, None] + steps[None]).reshape(-1, 3)
        keys = voxel_keys((cells + 0.5) * voxel, voxel)
        return cls(np.unique(keys), voxel)

    def dynamic(self, points: np.ndarray) -> np.ndarray:
        """Mask of the points (N, 3) in W outside the static map."""
        k = voxel_keys(np.asarray(points), self.voxel)
        i = np.clip(np.searchsorted(self.keys, k), 0, len(self.keys) - 1)
        return self.keys[i] != k
