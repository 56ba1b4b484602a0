"""The simulator's ground truth in the refiner's types, for tests only (a method never reads gt.npz)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.capture.trajectory import Trajectory


def gt_trajectory(capture: Path) -> Trajectory:
    """The simulator's LiDAR poses at each frame's last column, on the sensor clock."""
    gt = np.load(capture / "gt.npz")
    t0 = float(gt["sensor_clock_start_ns"]) * 1e-9
    poses = gt["frame_world_T_lidar"]
    return Trajectory(gt["frame_column_times_s"][:, -1] + t0, poses[:, :3, 3],
                      Rotation.from_matrix(poses[:, :3, :3]).as_quat(), source="gt")
