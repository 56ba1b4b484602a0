"""LiDAR scans of a capture, decoded lazily one at a time (a 20-minute capture is 24,000 frames of 128 x 1024)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.xyz import XyzLut, cartesian


@dataclass
class Scan:
    """One frame: per-column sensor times and the points of every pixel in the sensor frame (0 where no return)."""
    index: int                   # position in the capture, from 0
    frame_id: int                # the sensor's frame counter
    column_times_s: np.ndarray   # (W,) sensor clock, seconds; NaN for columns that did not arrive
    xyz: np.ndarray              # (H, W, 3) m, sensor frame
    range_mm: np.ndarray         # (H, W)
    complete: bool

    @property
    def end_time_s(self) -> float:
        """The last column's time: odometry poses and the simulator's frame poses are at the scan's end."""
        return float(np.nanmax(self.column_times_s))

    @property
    def start_time_s(self) -> float:
        return float(np.nanmin(self.column_times_s))

    def points(self, min_range_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) points with a return (farther than min_range_m) and (N,) their column times."""
        keep = self.range_mm > int(min_range_m * 1000)
        keep &= np.isfinite(self.column_times_s)[None, :]
        t = np.broadcast_to(self.column_times_s[None, :], self.range_mm.shape)
        return self.xyz[keep], t[keep]


def scan_of(index: int, frame: LidarFrame, lut: XyzLut) -> Scan:
    ok = (frame.status & 1) != 0
    times = np.where(ok, frame.timestamp.astype(np.float64) * 1e-9, np.nan)
    rng = np.where(ok[None, :], frame.range, 0)
    return Scan(index, frame.frame_id, times, cartesian(rng, lut), rng, frame.complete)
