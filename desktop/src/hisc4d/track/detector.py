"""Person candidates in one LiDAR frame: the seam where a detector plugs in.

A detector takes a frame's points in W that are not part of the static scene and returns boxes. The tracker needs
nothing else from it, so a learned 3-D detector (the paper's pretrained one) can replace `ClusterDetector` by
implementing `Detector.detect` with the same arguments and result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import open3d as o3d


@dataclass
class Box:
    """An axis-aligned box in W (Z up) around one candidate person."""
    center: np.ndarray  # (3,) m
    size: np.ndarray    # (3,) extent along X, Y, Z, m
    score: float = 1.0  # the detector's confidence (clusters: 1)
    points: int = 0     # points inside


class Detector(Protocol):
    def detect(self, points_world: np.ndarray, sensor_position: np.ndarray) -> list[Box]:
        """Candidate people among a frame's dynamic points (N, 3) in W, seen from `sensor_position` (3,)."""
        ...


@dataclass
class ClusterDetector:
    """Euclidean clusters (Open3D DBSCAN) of person size: no network trained elsewhere.

    Person size is lenient because the head-mounted sensor often sees only part of a body (legs near it, the upper
    body far away): horizontal extent <= max_width_m, vertical extent in [min_height_m, max_height_m]."""
    voxel_m: float = 0.05   # one point per voxel before clustering (a body beside the sensor has 15,000 returns)
    eps_m: float = 0.2
    min_points: int = 4
    min_cluster_points: int = 10
    max_width_m: float = 1.3
    min_height_m: float = 0.25
    max_height_m: float = 2.3

    def detect(self, points_world: np.ndarray, sensor_position: np.ndarray) -> list[Box]:
        if len(points_world) < self.min_cluster_points:
            return []
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points_world, np.float64)))
        cloud = cloud.voxel_down_sample(self.voxel_m)
        pts = np.asarray(cloud.points)
        labels = np.asarray(cloud.cluster_dbscan(self.eps_m, self.min_points, print_progress=False))
        boxes = []
        for label in range(labels.max() + 1 if len(labels) else 0):
            p = pts[labels == label]
            if len(p) < self.min_cluster_points:
                continue
            lo, hi = p.min(0), p.max(0)
            size = hi - lo
            if max(size[0], size[1]) > self.max_width_m or not self.min_height_m <= size[2] <= self.max_height_m:
                continue
            boxes.append(Box(0.5 * (lo + hi), size, 1.0, len(p)))
        return boxes
