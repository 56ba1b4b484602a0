"""Keyframes: chosen along the odometry every ~1 m or ~10 degrees; their scans deskewed column by column and kept
in a gravity-levelled frame (the keyframe's position and heading, no roll or pitch) for place recognition and
registration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.slam.scans import ImuData, Scan
from hisc4d.slam.trajectory import Trajectory, invert

G = 9.80665


@dataclass(frozen=True)
class KeyframeParams:
    distance_m: float = 2.0     # 1 m: twice the time and, on the 60 s building, no better map
    angle_deg: float = 20.0
    blind_m: float = 1.0        # nearer returns are the wearer's own body (FAST-LIO's blind radius)
    max_range_m: float = 80.0
    voxel_m: float = 0.05       # the stored cloud: one averaged point per voxel
    deskew_block_columns: int = 32  # returns are averaged within this many columns (2.5 ms at 20 Hz) before deskew


@dataclass
class KeyframeCloud:
    points: np.ndarray  # (N, 3) float32, the keyframe's level frame
    views: np.ndarray   # (N, 3) float32, unit vectors from each point towards the sensor that saw it


def select_keyframes(traj: Trajectory, distance_m: float = 1.0, angle_deg: float = 10.0,
                     eligible: np.ndarray | None = None) -> np.ndarray:
    """Indices of poses (of a levelled trajectory) that moved `distance_m` or turned their heading by
    `angle_deg` since the previous keyframe. Nods and tilts of the head do not count: they change no place.
    Only `eligible` poses (all by default; the first always) become keyframes: the next eligible one stands in."""
    yaw = np.array([heading(p) for p in traj.poses])
    pos = traj.positions
    keep = [0]
    for i in range(1, len(traj)):
        if eligible is not None and not eligible[i]:
            continue
        j = keep[-1]
        turned = abs(np.degrees(np.angle(np.exp(1j * (yaw[i] - yaw[j])))))
        if np.linalg.norm(pos[i] - pos[j]) >= distance_m or turned >= angle_deg:
            keep.append(i)
    return np.array(keep)


def deskew_ready(times: np.ndarray, period_s: float) -> np.ndarray:
    """Poses whose scan the trajectory covers: the pose before it is at most 1.5 scan periods older (after scans
    the live odometry skipped, the sweep's motion would be interpolated from a pose a gap away)."""
    return np.r_[True, np.diff(times) <= 1.5 * period_s]


def heading(pose: np.ndarray) -> float:
    """Yaw (about +Z) of the sensor's forward axis; of its -Z axis where forward is near vertical."""
    x = pose[:3, 0]
    if np.hypot(x[0], x[1]) < 0.2:
        x = -pose[:3, 2]
    return float(np.arctan2(x[1], x[0]))


def level_frame(pose: np.ndarray) -> np.ndarray:
    """The pose's position with only its heading (yaw about +Z): a gravity-levelled frame."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("z", heading(pose)).as_matrix()
    out[:3, 3] = pose[:3, 3]
    return out


def static_window(imu: ImuData, window_s: float = 1.0) -> slice:
    """The stillest `window_s` of the samples (least gyro and accelerometer spread): the wearer standing."""
    n = len(imu.times)
    if n < 3:
        return slice(0, n)
    rate = (n - 1) / max(imu.times[-1] - imu.times[0], 1e-9)
    w = int(np.clip(round(window_s * rate), 2, n))
    best, best_score = 0, np.inf
    for start in range(0, n - w + 1, max(1, w // 4)):
        s = slice(start, start + w)
        score = np.linalg.norm(imu.gyro[s].std(0)) * 10.0 + np.linalg.norm(imu.accel[s].std(0))
        if score < best_score:
            best, best_score = start, score
    return slice(best, best + w)


def sensor_T_imu(info) -> np.ndarray:
    """The metadata's imu_to_sensor_transform with its translation in metres."""
    t = np.array(info.imu_to_sensor_transform, np.float64)
    t[:3, 3] *= 0.001
    return t


def gravity_levelling(traj: Trajectory, imu: ImuData, sensor_T_imu: np.ndarray) -> tuple[np.ndarray, float]:
    """The world rotation that turns the trajectory's frame so that gravity points along -Z, from the
    accelerometer while the wearer stands still (it then measures +g along world up). Returns (4x4, tilt deg)."""
    if len(imu.times) < 3:
        return np.eye(4), 0.0
    s = static_window(imu)
    world_R_sensor = traj.at(imu.times[s])[:, :3, :3]
    up_sensor = imu.accel[s] @ sensor_T_imu[:3, :3].T
    up = np.einsum("nij,nj->i", world_R_sensor, up_sensor)
    up /= np.linalg.norm(up)
    rot, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [up])
    out = np.eye(4)
    out[:3, :3] = rot.as_matrix()
    return out, float(np.degrees(np.arccos(np.clip(up[2], -1, 1))))


def voxel_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    """One int64 per voxel (21 bits an axis: +-50 km at 5 cm)."""
    ijk = np.floor(points / voxel).astype(np.int64) + (1 << 20)
    return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]


@dataclass
class Groups:
    """Equal keys gathered: `order` sorts the keys, group g is order[starts[g]:starts[g] + counts[g]], and
    inverse[i] is item i's group (groups in increasing key order, as np.unique's; three times faster than
    np.unique with return_inverse, whose stable sort is not needed here)."""
    order: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    keys: np.ndarray

    def sums(self, values: np.ndarray) -> np.ndarray:
        return np.add.reduceat(values[self.order], self.starts, axis=0)

    @property
    def inverse(self) -> np.ndarray:
        out = np.empty(len(self.order), np.int64)
        out[self.order] = np.repeat(np.arange(len(self.starts)), self.counts)
        return out


def group(keys: np.ndarray) -> Groups:
    order = np.argsort(keys)
    ordered = keys[order]
    starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]]) if len(keys) else np.zeros(0, np.int64)
    counts = np.diff(np.r_[starts, len(keys)])
    return Groups(order, starts, counts, ordered[starts])


def voxel_mean(points: np.ndarray, voxel: float, *extra: np.ndarray) -> list[np.ndarray]:
    """One averaged point per voxel (and the same average of each extra per-point array)."""
    g = group(voxel_keys(points, voxel))
    return [g.sums(a) / g.counts[:, None] for a in (points, *extra)]


def deskewed_cloud(scan: Scan, traj: Trajectory, frame: np.ndarray, params: KeyframeParams) -> KeyframeCloud:
    """The scan's returns in `frame` (world_T_frame), each moved by the pose at its own firing time.

    Thinned before it is deskewed: the returns are averaged per voxel in the sensor frame, within blocks of
    `deskew_block_columns` columns (a few milliseconds of the sweep, so a voxel's returns fired at nearly one
    time), and only the averages are moved, each by the pose at its block's mean column. Deskewing the average is
    the average of the deskewed returns up to the motion within a block (under a millimetre walking)."""
    xyz = scan.xyz
    h, w = xyz.shape[:2]
    col_ok = np.isfinite(scan.column_times)
    rng2 = np.einsum("hwk,hwk->hw", xyz, xyz)
    mask = (rng2 > params.blind_m ** 2) & (rng2 < params.max_range_m ** 2) & col_ok[None, :]
    cols = np.nonzero(mask)[1]
    if len(cols) == 0:
        return KeyframeCloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32))
    p = np.asarray(xyz, np.float64).reshape(-1, 3)[mask.ravel()]
    # one int64 per (voxel, column block): the sensor-frame voxel index fits in max_range / voxel per axis
    half = int(np.ceil(params.max_range_m / params.voxel_m)) + 1
    ijk = np.floor(p / params.voxel_m).astype(np.int64) + half
    side = 2 * half + 1
    blocks = -(-w // params.deskew_block_columns)
    keys = ((ijk[:, 0] * side + ijk[:, 1]) * side + ijk[:, 2]) * blocks + cols // params.deskew_block_columns
    g = group(keys)
    means = g.sums(np.column_stack([p, cols])) / g.counts[:, None]
    col = np.clip(np.rint(means[:, 3]).astype(np.int64), 0, w - 1)
    used = np.unique(col)
    column_poses = np.zeros((w, 4, 4))
    column_poses[used] = invert(frame) @ traj.at(scan.column_times[used])
    r, t = column_poses[col, :3, :3], column_poses[col, :3, 3]
    points = np.einsum("nij,nj->ni", r, means[:, :3]) + t
    views = t - points
    views /= np.maximum(np.linalg.norm(views, axis=1, keepdims=True), 1e-9)
    points, views = voxel_mean(points, params.voxel_m, views)
    views /= np.maximum(np.linalg.norm(views, axis=1, keepdims=True), 1e-9)
    return KeyframeCloud(points.astype(np.float32), views.astype(np.float32))
