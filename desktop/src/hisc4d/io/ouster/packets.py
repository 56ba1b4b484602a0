"""Per-datagram checks and IMU samples; every reject has a reason that the decoder counts."""

from __future__ import annotations

from enum import Enum

import numpy as np

from hisc4d.io.ouster.crc64 import crc64
from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.io.ouster.packet_format import (
    ACCEL32_IMU_NMEA,
    ACCEL32_IMU_RECORD,
    CRC_PLACEHOLDERS,
    PACKET_HEADER,
    PACKET_TYPE_IMU,
    PACKET_TYPE_LIDAR,
    PacketFormat,
)

G = np.float32(9.80665)
DEG = np.float32(np.pi / 180.0)


class Reject(str, Enum):
    TRUNCATED = "truncated"
    OVERSIZED = "oversized"
    WRONG_PACKET_TYPE = "wrong_packet_type"
    WRONG_INIT_ID = "wrong_init_id"
    WRONG_SERIAL = "wrong_serial"
    BAD_CRC = "bad_crc"


def check_packet(p: bytes, size: int, fmt: PacketFormat, info: SensorInfo, packet_type: int,
                 legacy: bool, has_crc: bool) -> Reject | None:
    """Why the datagram is not a good packet of this stream, or None when it is."""
    if len(p) < size:
        return Reject.TRUNCATED
    if len(p) > size:
        return Reject.OVERSIZED
    if legacy:
        return None
    if fmt.packet_type(p) != packet_type:
        return Reject.WRONG_PACKET_TYPE
    iid = fmt.init_id(p)
    if info.init_id and iid and iid != info.init_id:
        return Reject.WRONG_INIT_ID
    sn = fmt.serial(p)
    if info.serial and sn and sn != info.serial:
        return Reject.WRONG_SERIAL
    if has_crc:
        stored = int.from_bytes(p[-8:], "little")
        if stored not in CRC_PLACEHOLDERS and stored != crc64(p[:-8]):
            return Reject.BAD_CRC
    return None


def check_lidar(p: bytes, fmt: PacketFormat, info: SensorInfo) -> Reject | None:
    return check_packet(p, fmt.lidar_packet_size, fmt, info, PACKET_TYPE_LIDAR, fmt.legacy, fmt.lidar_has_crc)


def check_imu(p: bytes, fmt: PacketFormat, info: SensorInfo) -> Reject | None:
    return check_packet(p, fmt.imu_packet_size, fmt, info, PACKET_TYPE_IMU, fmt.imu_profile == "LEGACY",
                        fmt.imu_has_crc)


def imu_samples(p: bytes, fmt: PacketFormat) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ts (N,) uint64 ns, accel (N,3) m/s^2, gyro (N,3) rad/s) of one checked IMU packet."""
    if fmt.imu_profile == "LEGACY":
        ts = np.frombuffer(p, "<u8", 1, 16)  # gyro_ts, as ouster-sdk stamps the sample
        v = np.frombuffer(p, "<f4", 6, 24)
        # float32 arithmetic, as ouster-sdk does it, so that the values agree to the bit
        with np.errstate(over="ignore", invalid="ignore"):  # a damaged packet may hold anything
            accel = (v[:3] * G).astype(np.float64)[None, :]
            gyro = (v[3:] * DEG).astype(np.float64)[None, :]
        return ts.copy(), accel, gyro
    n = fmt.imu_measurements
    rec = np.frombuffer(p, np.uint8, n * ACCEL32_IMU_RECORD, PACKET_HEADER + ACCEL32_IMU_NMEA).reshape(n, -1)
    ts = rec[:, 0:8].copy().view("<u8").ravel()
    status = rec[:, 10:12].copy().view("<u2").ravel()
    values = rec[:, 12:36].copy().view("<f4").astype(np.float64)
    ok = (status & 1).astype(bool)
    return ts[ok], values[ok, 0:3], values[ok, 3:6]
