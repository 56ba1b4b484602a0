"""Planes of a point cloud by RANSAC (Open3D's segment_plane), extracted one after another."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d


@dataclass(frozen=True)
class Plane:
    normal: np.ndarray  # (3,) unit
    offset: float       # n . p + offset = 0 on the plane
    inliers: int
    centroid: np.ndarray  # (3,) of the inliers
    extent_m: float       # the inliers' largest spread along the plane

    def distance(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(p) @ self.normal + self.offset

    def flipped(self) -> "Plane":
        return Plane(-self.normal, -self.offset, self.inliers, self.centroid, self.extent_m)


def find_planes(points: np.ndarray, max_planes: int = 8, distance_m: float = 0.03, min_inliers: int = 500,
                voxel_m: float = 0.05, seed: int = 0) -> list[Plane]:
    """Up to max_planes planes, largest first: each RANSAC fit removes its inliers before the next."""
    o3d.utility.random.seed(seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    if voxel_m > 0:
        cloud = cloud.voxel_down_sample(voxel_m)
    planes = []
    for _ in range(max_planes):
        if len(cloud.points) < min_inliers:
            break
        model, idx = cloud.segment_plane(distance_threshold=distance_m, ransac_n=3, num_iterations=1000)
        if len(idx) < min_inliers:
            break
        a, b, c, d = model
        n = np.array([a, b, c], np.float64)
        norm = np.linalg.norm(n)
        pts = np.asarray(cloud.select_by_index(idx).points)
        centre = pts.mean(axis=0)
        spread = pts - centre
        extent = float(np.ptp(spread @ np.linalg.svd(spread, full_matrices=False)[2][0]))
        planes.append(Plane(n / norm, float(d / norm), len(idx), centre, extent))
        cloud = cloud.select_by_index(idx, invert=True)
    return planes
