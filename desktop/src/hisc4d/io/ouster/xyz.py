"""Points from ranges: a per-pixel direction and offset table, in ouster-sdk's order of operations."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hisc4d.io.ouster.metadata import SensorInfo

RANGE_UNIT = 0.001  # metres per millimetre


@dataclass(frozen=True)
class XyzLut:
    direction: np.ndarray  # (H, W, 3), metres per millimetre of range
    offset: np.ndarray     # (H, W, 3), metres


def make_xyz_lut(info: SensorInfo, transform: np.ndarray | None = None) -> XyzLut:
    """Table for the staggered image; `transform` replaces lidar_to_sensor (e.g. to add extrinsics)."""
    h, w = info.pixels_per_column, info.columns_per_frame
    beam = info.beam_to_lidar_transform
    t = info.lidar_to_sensor_transform if transform is None else transform
    n = beam[0, 3] if beam[2, 3] == 0 else math.sqrt(beam[0, 3] ** 2 + beam[2, 3] ** 2)
    encoder = 2.0 * math.pi - np.arange(w, dtype=np.float64) * (math.pi * 2.0 / w)
    azimuth = -info.beam_azimuth_angles * math.pi / 180.0
    altitude = info.beam_altitude_angles * math.pi / 180.0
    e = np.broadcast_to(encoder[None, :], (h, w))
    a = azimuth[:, None]
    p = altitude[:, None]
    d = np.stack(np.broadcast_arrays(np.cos(e + a) * np.cos(p), np.sin(e + a) * np.cos(p), np.sin(p)), axis=-1)
    o = np.stack(
        np.broadcast_arrays(
            np.cos(e) * beam[0, 3] - d[..., 0] * n, np.sin(e) * beam[0, 3] - d[..., 1] * n, -d[..., 2] * n + beam[2, 3]
        ),
        axis=-1,
    )
    r, tr = t[:3, :3], t[:3, 3]
    # Column by column, as ouster-sdk sums them, so that the results agree to the last bit.
    direction = d[..., 0:1] * r[:, 0] + d[..., 1:2] * r[:, 1] + d[..., 2:3] * r[:, 2]
    offset = o[..., 0:1] * r[:, 0] + o[..., 1:2] * r[:, 1] + o[..., 2:3] * r[:, 2] + tr
    return XyzLut(direction * RANGE_UNIT, offset * RANGE_UNIT)


def cartesian(range_mm: np.ndarray, lut: XyzLut) -> np.ndarray:
    """(..., H, W) ranges to (..., H, W, 3) points; exactly 0 where there is no return."""
    xyz = range_mm.astype(np.float64)[..., None] * lut.direction
    xyz += lut.offset  # in place: one (H, W, 3) array per frame, not three
    np.copyto(xyz, 0.0, where=(range_mm == 0)[..., None])
    return xyz
