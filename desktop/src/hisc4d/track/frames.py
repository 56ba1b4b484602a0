"""The capture's LiDAR frames in W, one at a time: each column moved by the trajectory's pose at its firing time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from hisc4d.capture.folder import Capture
from hisc4d.slam.trajectory import Trajectory, invert

BLIND_M = 0.3  # nearer returns are the wearer's own head and the rig (its body is removed by its mesh)
MAX_RANGE_M = 40.0
MATCH_S = 2e-3        # a scan belongs to the trajectory pose within this of its last column


@dataclass
class WorldFrame:
    index: int                 # position among the trajectory's (= the sync stage's LiDAR frame) times
    time_s: float              # the scan's last column, sensor clock
    world_T_lidar: np.ndarray  # (4, 4) the sensor at that time, in W
    points: np.ndarray         # (N, 3) deskewed returns in W, BLIND_M < range < MAX_RANGE_M
    pixels: np.ndarray         # (N,) their range-image pixels, row * columns + column


def world_frames(capture: Capture, trajectory: Trajectory, world_T_traj: np.ndarray, frame_times_s: np.ndarray,
                 start: int = 0, stop: int | None = None) -> Iterator[WorldFrame]:
    """The scans whose end falls on one of `frame_times_s` (the LiDAR frame times of the sync stage), in W.

    trajectory: world_T_sensor at scan ends (TUM, sensor clock) in its own world; world_T_traj carries it into W."""
    traj = trajectory.transformed(world_T_traj)
    for scan in capture.scans(start, stop):
        cols = np.isfinite(scan.column_times_s)
        if not cols.any():
            continue
        end = scan.end_time_s
        i = int(np.clip(np.searchsorted(frame_times_s, end), 1, len(frame_times_s) - 1))
        i = i if abs(frame_times_s[i] - end) < abs(frame_times_s[i - 1] - end) else i - 1
        if abs(frame_times_s[i] - end) > MATCH_S or end < traj.times[0] or end > traj.times[-1]:
            continue
        rng = np.linalg.norm(scan.xyz, axis=-1)
        mask = (rng > BLIND_M) & (rng < MAX_RANGE_M) & cols[None, :]
        column_poses = np.tile(np.eye(4), (scan.xyz.shape[1], 1, 1))
        column_poses[cols] = traj.at(scan.column_times_s[cols])
        r, c = np.nonzero(mask)
        p = scan.xyz[mask]
        world = np.einsum("nij,nj->ni", column_poses[c, :3, :3], p) + column_poses[c, :3, 3]
        yield WorldFrame(i, end, traj.at(end)[0], world, r * mask.shape[1] + c)


def to_sensor(world_T_lidar: np.ndarray, points_world: np.ndarray) -> np.ndarray:
    t = invert(world_T_lidar)
    return points_world @ t[:3, :3].T + t[:3, 3]
