"""A pose trajectory (times, positions, orientations) and the TUM text format (`t x y z qx qy qz qw`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hisc4d.errors import file_error


@dataclass
class Trajectory:
    times_s: np.ndarray            # (N,) on the LiDAR sensor clock, seconds
    positions: np.ndarray          # (N, 3) m
    quaternions: np.ndarray | None = None  # (N, 4) x, y, z, w (scipy's order)
    source: str = ""

    def __post_init__(self):
        self.times_s = np.asarray(self.times_s, np.float64).ravel()
        self.positions = np.asarray(self.positions, np.float64).reshape(-1, 3)
        if self.quaternions is not None:
            self.quaternions = np.asarray(self.quaternions, np.float64).reshape(-1, 4)
        if len(self.times_s) != len(self.positions):
            raise ValueError(f"{self.source or 'trajectory'}: {len(self.times_s)} times, {len(self.positions)} positions")

    def __len__(self) -> int:
        return len(self.times_s)

    def matrices(self) -> np.ndarray:
        """(N, 4, 4) poses; identity rotations where the trajectory has none."""
        from scipy.spatial.transform import Rotation

        out = np.tile(np.eye(4), (len(self), 1, 1))
        if self.quaternions is not None:
            out[:, :3, :3] = Rotation.from_quat(self.quaternions).as_matrix()
        out[:, :3, 3] = self.positions
        return out


def read_tum(path: str | Path) -> Trajectory:
    """TUM RGB-D format: one pose a line, `timestamp tx ty tz qx qy qz qw`, '#' comments."""
    path = Path(path)
    if not path.is_file():
        raise file_error(path, "no such trajectory file")
    rows = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 8:
            raise file_error(path, f"line {n}: {len(parts)} values, a TUM pose has 8 (t x y z qx qy qz qw)")
        try:
            rows.append([float(v) for v in parts])
        except ValueError:
            raise file_error(path, f"line {n}: not a number in {line!r}") from None
    if not rows:
        raise file_error(path, "no poses")
    a = np.array(rows)
    return Trajectory(a[:, 0], a[:, 1:4], a[:, 4:8], source=str(path))


def write_tum(traj: Trajectory, path: str | Path) -> None:
    q = traj.quaternions if traj.quaternions is not None else np.tile([0.0, 0.0, 0.0, 1.0], (len(traj), 1))
    rows = np.column_stack([traj.times_s, traj.positions, q])
    np.savetxt(path, rows, fmt=["%.9f"] + ["%.6f"] * 3 + ["%.9f"] * 4)
