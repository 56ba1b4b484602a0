"""Timed pose sequences: TUM files (time x y z qx qy qz qw), interpolation at any time, rigid-transform helpers."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from hisc4d.errors import file_error


@dataclass
class Trajectory:
    times: np.ndarray  # (N,) seconds, increasing
    poses: np.ndarray  # (N, 4, 4) world_T_sensor

    def __len__(self) -> int:
        return len(self.times)

    def at(self, t) -> np.ndarray:
        """Poses at times `t` (slerp of rotations, linear translations; clamped to the ends): (M, 4, 4)."""
        return interpolate_poses(self.times, self.poses, t, self._slerp)

    @cached_property
    def _slerp(self) -> Slerp | None:
        return Slerp(self.times, Rotation.from_matrix(self.poses[:, :3, :3])) if len(self.times) > 1 else None

    def transformed(self, left: np.ndarray) -> "Trajectory":
        """`left @ pose` for every pose (a change of the world frame)."""
        return Trajectory(self.times.copy(), left[None] @ self.poses)

    @property
    def positions(self) -> np.ndarray:
        return self.poses[:, :3, 3]


def interpolate_poses(times: np.ndarray, poses: np.ndarray, t, slerp: Slerp | None = None) -> np.ndarray:
    t = np.clip(np.atleast_1d(np.asarray(t, np.float64)), times[0], times[-1])
    out = np.tile(np.eye(4), (len(t), 1, 1))
    if len(times) == 1:
        out[:] = poses[0]
        return out
    slerp = slerp or Slerp(times, Rotation.from_matrix(poses[:, :3, :3]))
    out[:, :3, :3] = slerp(t).as_matrix()
    for k in range(3):
        out[:, k, 3] = np.interp(t, times, poses[:, k, 3])
    return out


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4)."""
    out = np.zeros_like(T)
    r = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = r
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Angle of rotation matrices (..., 3, 3) in degrees."""
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def read_tum(path: str | Path) -> Trajectory:
    """A TUM trajectory file; '#' lines are comments. Bad lines or times that go back name the line."""
    path = Path(path)
    if not path.is_file():
        raise file_error(path, "no such trajectory file")
    rows = []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        try:
            values = [float(v) for v in parts]
        except ValueError:
            raise file_error(path, f"line {n} is not numbers: {line[:60]!r}") from None
        if len(values) != 8:
            raise file_error(path, f"line {n} has {len(values)} values, not the 8 of TUM (time x y z qx qy qz qw)")
        if not np.all(np.isfinite(values)):
            raise file_error(path, f"line {n} holds a value that is not a finite number: {line[:60]!r}")
        rows.append(values)
    if not rows:
        raise file_error(path, "holds no poses")
    a = np.array(rows)
    if np.any(np.diff(a[:, 0]) <= 0):
        bad = int(np.flatnonzero(np.diff(a[:, 0]) <= 0)[0]) + 2
        raise file_error(path, f"times do not increase at pose {bad}")
    q = a[:, 4:8]
    norms = np.linalg.norm(q, axis=1)
    if np.any(norms < 1e-6):
        raise file_error(path, f"pose {int(np.argmin(norms)) + 1} has a zero quaternion")
    poses = np.tile(np.eye(4), (len(a), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(q / norms[:, None]).as_matrix()
    poses[:, :3, 3] = a[:, 1:4]
    return Trajectory(a[:, 0], poses)


def write_tum(path: str | Path, traj: Trajectory, comment: str | None = None) -> None:
    q = Rotation.from_matrix(traj.poses[:, :3, :3]).as_quat()
    data = np.column_stack([traj.times, traj.poses[:, :3, 3], q])
    header = "time x y z qx qy qz qw" + (f"\n{comment}" if comment else "")
    np.savetxt(path, data, fmt=["%.9f"] + ["%.6f"] * 3 + ["%.9f"] * 4, header=header)
