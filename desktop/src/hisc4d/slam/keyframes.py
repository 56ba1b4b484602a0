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
    distance_m: float = 1.0
    angle_deg: float = 10.0
    blind_m: float = 1.0        # nearer returns are the wearer's own body (FAST-LIO's blind radius)
    max_range_m: float = 80.0
    voxel_m: float = 0.05       # the stored cloud: one averaged point per voxel


@dataclass
class KeyframeCloud:
    points: np.ndarray  # (N, 3) float32, the keyframe's level frame
    views: np.ndarray   # (N, 3) float32, unit vectors from each point towards the sensor that saw it


def select_keyframes(traj: Trajectory, distance_m: float = 1.0, angle_deg: float = 10.0) -> np.ndarray:
    """Indices of poses (of a levelled trajectory) that moved `distance_m` or turned their heading by
    `angle_deg` since the previous keyframe. Nods and tilts of the head do not count: they change no place."""
    yaw = np.array([heading(p) for p in traj.poses])
    pos = traj.positions
    keep = [0]
    for i in range(1, len(traj)):
        j = keep[-1]
        turned = abs(np.degrees(np.angle(np.exp(1j * (yaw[i] - yaw[j])))))
        if np.linalg.norm(pos[i] - pos[j]) >= distance_m or turned >= angle_deg:
            keep.append(i)
    return np.array(keep)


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


def voxel_mean(points: np.ndarray, voxel: float, *extra: np.ndarray) -> list[np.ndarray]:
    """One averaged point per voxel (and the same average of each extra per-point array)."""
    _, inverse, counts = np.unique(voxel_keys(points, voxel), return_inverse=True, return_counts=True)
    out = []
    for a in (points, *extra):
        sums = np.stack([np.bincount(inverse, weights=a[:, k], minlength=len(counts)) for k in range(a.shape[1])],
                        axis=1)
        out.append(sums / counts[:, None])
    return out


def deskewed_cloud(scan: Scan, traj: Trajectory, frame: np.ndarray, params: KeyframeParams) -> KeyframeCloud:
    """The scan's returns in `frame` (world_T_frame), each column moved by the pose at its own firing time."""
    xyz = scan.xyz
    rng = np.linalg.norm(xyz, axis=-1)
    cols = np.isfinite(scan.column_times)
    mask = (rng > params.blind_m) & (rng < params.max_range_m) & cols[None, :]
    column_poses = np.tile(np.eye(4), (xyz.shape[1], 1, 1))
    column_poses[cols] = invert(frame) @ traj.at(scan.column_times[cols])
    _, c = np.nonzero(mask)
    p = xyz[mask]
    r, t = column_poses[c, :3, :3], column_poses[c, :3, 3]
    points = np.einsum("nij,nj->ni", r, p) + t
    views = t - points
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    if len(points) == 0:
        return KeyframeCloud(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32))
    points, views = voxel_mean(points, params.voxel_m, views)
    views /= np.maximum(np.linalg.norm(views, axis=1, keepdims=True), 1e-9)
    return KeyframeCloud(points.astype(np.float32), views.astype(np.float32))
