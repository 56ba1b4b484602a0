"""Ouster packets from frames: the inverse of the decoder, for the simulated capture rig.

The bytes follow the same table (`packet_format`) that the decoder reads, so a round trip through
`hisc4d.io.ouster.source` gives back what went in. Supported: the lidar profiles LEGACY, RNG19_RFL8_SIG16_NIR16,
RNG19_RFL8_SIG16_NIR16_DUAL and RNG15_RFL8_NIR8 with the STANDARD header, and LEGACY 48-byte IMU packets.
"""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np

from hisc4d.io.ouster.crc64 import crc64
from hisc4d.io.ouster.metadata import SensorInfo, parse_metadata
from hisc4d.io.ouster.packet_format import (
    CRC_PLACEHOLDERS,
    LEGACY_IMU_SIZE,
    PACKET_TYPE_LIDAR,
    Field,
    PacketFormat,
    make_packet_format,
)

ENCODABLE_PROFILES = ("LEGACY", "RNG19_RFL8_SIG16_NIR16", "RNG19_RFL8_SIG16_NIR16_DUAL", "RNG15_RFL8_NIR8")
LIDAR_MODES = ("512x10", "512x20", "1024x10", "1024x20", "2048x10", "4096x5")
SIM_LIDAR_PORT, SIM_IMU_PORT = 7502, 7503
SIM_INIT_ID = 0x51AB1E          # fixed, so that simulated runs are byte for byte repeatable
SIM_SERIAL = 992200000001       # no real sensor's serial, so a simulated pcap is never mistaken for a recording
ENCODER_TICKS_PER_REV = 90112   # the LEGACY column header's encoder count for a full turn
LEGACY_STATUS_VALID = 0xFFFFFFFF
STATUS_VALID = 1
FIRMWARE2_CRC_PLACEHOLDER = CRC_PLACEHOLDERS[1]
G = np.float32(9.80665)
DEG = np.float32(np.pi / 180.0)


def _check_encodable(info: SensorInfo) -> PacketFormat:
    if info.lidar_profile not in ENCODABLE_PROFILES:
        raise ValueError(f"cannot encode the {info.lidar_profile} profile (supported: {', '.join(ENCODABLE_PROFILES)})")
    if info.header_type != "STANDARD":
        raise ValueError(f"cannot encode the {info.header_type} header")
    return make_packet_format(info)


def _stored_values(values: np.ndarray, f: Field, name: str, saturate: bool) -> np.ndarray:
    """The u64 that, masked and shifted as the decoder does, reads back `values` (rounded to the field's unit)."""
    v = np.asarray(values).astype(np.int64)
    lsb = (f.mask & -f.mask).bit_length() - 1  # the field's lowest bit within the u64 at `offset`
    unit_bits = lsb - f.shift                   # > 0 when the field counts coarser units (low-bandwidth range)
    if unit_bits > 0:
        v = (v + (1 << (unit_bits - 1))) >> unit_bits  # to the nearest unit, as close to the true value as it gets
    top = f.mask >> lsb
    if saturate:
        v = np.clip(v, 0, top)
    elif v.size and (v.min() < 0 or v.max() > top):
        raise ValueError(f"{name}: values {v.min()}..{v.max()} do not fit the field (0..{top} units)")
    return (v.astype(np.uint64) << np.uint64(lsb)) & np.uint64(f.mask)


def _put_field(pixels: np.ndarray, stored: np.ndarray, f: Field) -> None:
    """ORs the little-endian bytes of `stored` into (..., pixel_size) pixel bytes at the field's offset."""
    nbytes = (f.mask.bit_length() + 7) // 8
    for k in range(nbytes):
        if f.offset + k < pixels.shape[-1]:
            pixels[..., f.offset + k] |= ((stored >> np.uint64(8 * k)) & np.uint64(0xFF)).astype(np.uint8)


def _put_u(buf: np.ndarray, offset: int, values: np.ndarray, dtype: str) -> None:
    """Writes one little-endian integer per row of the (N, size) byte array `buf` at `offset`."""
    raw = np.ascontiguousarray(np.asarray(values).astype(dtype)).view(np.uint8).reshape(len(buf), -1)
    buf[:, offset : offset + raw.shape[1]] = raw


def quantise_range_mm(range_mm: np.ndarray, info: SensorInfo) -> np.ndarray:
    """Ranges as the profile can carry them: whole mm, or 8 mm steps for low bandwidth (rounded to nearest)."""
    fmt = _check_encodable(info)
    f = fmt.fields["RANGE"]
    unit_bits = (f.mask & -f.mask).bit_length() - 1 - f.shift
    r = np.asarray(range_mm).astype(np.int64)
    if unit_bits > 0:
        r = ((r + (1 << (unit_bits - 1))) >> unit_bits) << unit_bits
    return r.astype(np.uint32)


def encode_lidar_packets(
    info: SensorInfo,
    frame_id: int,
    timestamp_ns: np.ndarray,
    measurement_id: np.ndarray,
    range_mm: np.ndarray,
    reflectivity: np.ndarray | None = None,
    signal: np.ndarray | None = None,
    near_ir: np.ndarray | None = None,
    range2_mm: np.ndarray | None = None,
    status: np.ndarray | None = None,
) -> list[bytes]:
    """Lidar packets of one frame.

    Columns are given in the order they are sent, `columns_per_packet` per packet: timestamp (C,) ns,
    measurement_id (C,), and per-pixel arrays (H, C) in the staggered order the decoder outputs (column j holds
    the pixels of measurement_id[j]). `status` defaults to valid; invalid columns are still sent, as sensors do.
    Ranges above the field's reach raise ValueError; reflectivity, signal and near-IR saturate, as on a sensor.
    Pixel fields the profile does not carry (signal in low bandwidth, range2 in single return) are left out.
    """
    fmt = _check_encodable(info)
    h, cpp = info.pixels_per_column, info.columns_per_packet
    timestamp_ns = np.asarray(timestamp_ns, np.uint64)
    measurement_id = np.asarray(measurement_id)
    n_cols = len(timestamp_ns)
    if n_cols % cpp or len(measurement_id) != n_cols:
        raise ValueError(f"{n_cols} timestamps and {len(measurement_id)} measurement ids: need equal counts, a "
                         f"multiple of {cpp} columns per packet")
    pixel_arrays = {"RANGE": range_mm, "REFLECTIVITY": reflectivity, "SIGNAL": signal, "NEAR_IR": near_ir,
                    "RANGE2": range2_mm}
    for name, arr in pixel_arrays.items():
        if arr is not None and np.shape(arr) != (h, n_cols):
            raise ValueError(f"{name}: shape {np.shape(arr)}, expected {(h, n_cols)}")
    if status is None:
        status = np.full(n_cols, LEGACY_STATUS_VALID if fmt.legacy else STATUS_VALID, np.uint64)

    pixels = np.zeros((n_cols, h, fmt.pixel_size), np.uint8)
    for name, arr in pixel_arrays.items():
        if arr is None or name not in fmt.fields:
            continue
        f = fmt.fields[name]
        stored = _stored_values(np.asarray(arr).T, f, name, saturate=not name.startswith("RANGE"))
        _put_field(pixels, stored, f)

    cols = np.zeros((n_cols, fmt.column_size), np.uint8)
    _put_u(cols, 0, timestamp_ns, "<u8")
    _put_u(cols, 8, measurement_id, "<u2")
    if fmt.legacy:
        _put_u(cols, 10, np.full(n_cols, frame_id & 0xFFFF), "<u2")
        ticks = measurement_id.astype(np.int64) * ENCODER_TICKS_PER_REV // info.columns_per_frame
        _put_u(cols, 12, ticks, "<u4")
        _put_u(cols, fmt.column_size - 4, status, "<u4")
    else:
        _put_u(cols, 10, status, "<u2")
    cols[:, fmt.column_header : fmt.column_header + h * fmt.pixel_size] = pixels.reshape(n_cols, -1)

    n_packets = n_cols // cpp
    packets = np.zeros((n_packets, fmt.lidar_packet_size), np.uint8)
    body = slice(fmt.packet_header, fmt.packet_header + cpp * fmt.column_size)
    packets[:, body] = cols.reshape(n_packets, -1)
    if fmt.legacy:
        return [p.tobytes() for p in packets]
    header = np.zeros((n_packets, fmt.packet_header), np.uint8)
    _put_u(header, 0, np.full(n_packets, PACKET_TYPE_LIDAR), "<u2")
    _put_u(header, 2, np.full(n_packets, frame_id & 0xFFFF), "<u2")
    header[:, 4:7] = np.frombuffer(info.init_id.to_bytes(3, "little"), np.uint8)
    header[:, 7:12] = np.frombuffer(info.serial.to_bytes(5, "little"), np.uint8)
    packets[:, : fmt.packet_header] = header
    out = []
    for p in packets:
        data = bytearray(p.tobytes())
        # Firmware 3 seals each packet with a CRC; firmware 2 leaves its placeholder in the slot.
        seal = crc64(bytes(data[:-8])) if fmt.lidar_has_crc else FIRMWARE2_CRC_PLACEHOLDER
        data[-8:] = seal.to_bytes(8, "little")
        out.append(bytes(data))
    return out


def encode_legacy_imu_packet(sys_ts_ns: int, accel_ts_ns: int, gyro_ts_ns: int, accel_g, gyro_deg_s) -> bytes:
    """One 48-byte LEGACY IMU packet: three u64 timestamps, then accel (g) and gyro (deg/s) as float32."""
    p = np.zeros(LEGACY_IMU_SIZE, np.uint8)
    p[0:24] = np.array([sys_ts_ns, accel_ts_ns, gyro_ts_ns], "<u8").view(np.uint8)
    p[24:48] = np.concatenate([np.asarray(accel_g, np.float64), np.asarray(gyro_deg_s, np.float64)]).astype(
        "<f4").view(np.uint8)
    return p.tobytes()


def encode_legacy_imu_packets(timestamp_ns: np.ndarray, accel_mps2: np.ndarray, gyro_rps: np.ndarray) -> list[bytes]:
    """LEGACY IMU packets for samples in SI units; every packet's three timestamps are the sample's time.

    The conversion to g and deg/s divides by the same float32 constants the decoder multiplies by, so the round
    trip is exact to float32 rounding."""
    accel_g = (np.asarray(accel_mps2, np.float64).astype(np.float32) / G)
    gyro_dps = (np.asarray(gyro_rps, np.float64).astype(np.float32) / DEG)
    return [encode_legacy_imu_packet(int(t), int(t), int(t), a, g)
            for t, a, g in zip(np.asarray(timestamp_ns, np.uint64), accel_g, gyro_dps)]


def _scaled_pixel_shift(shift: list, base_width: int, width: int) -> list[int]:
    # The stagger is a fixed angle, so it counts twice the columns at twice the resolution.
    return [int(round(s * width / base_width)) for s in shift]


def sensor_info_for_simulation(
    base_metadata_path: str | Path,
    lidar_mode: str = "1024x20",
    profile: str = "RNG19_RFL8_SIG16_NIR16",
    init_id: int = SIM_INIT_ID,
    serial: int = SIM_SERIAL,
) -> tuple[str, SensorInfo]:
    """Metadata JSON text for a simulated sensor, and its SensorInfo.

    Beam angles, transforms, product line and firmware stay those of the real file; the mode, lidar profile,
    ports (7502 lidar, 7503 IMU, LEGACY IMU), init_id and serial are the simulator's, and the column window is the
    full frame (a real file may carry a narrower one)."""
    if lidar_mode not in LIDAR_MODES:
        raise ValueError(f"lidar_mode '{lidar_mode}' is not one of {', '.join(LIDAR_MODES)}")
    if profile not in ENCODABLE_PROFILES:
        raise ValueError(f"profile '{profile}' is not one of {', '.join(ENCODABLE_PROFILES)}")
    path = Path(base_metadata_path)
    doc = copy.deepcopy(json.loads(path.read_text(encoding="utf-8")))
    width = int(re.match(r"(\d+)x", lidar_mode).group(1))
    nested = "lidar_data_format" in doc
    if nested:
        config, df, sensor = doc["config_params"], doc["lidar_data_format"], doc["sensor_info"]
    else:
        config = sensor = doc
        df = doc.get("data_format")
        if not isinstance(df, dict):
            raise ValueError(f"{path}: a firmware-1 file without data_format cannot carry a lidar profile")
    base_width = int(df["columns_per_frame"])
    df.update(columns_per_frame=width, column_window=[0, width - 1], udp_profile_lidar=profile,
              udp_profile_imu="LEGACY",
              pixel_shift_by_row=_scaled_pixel_shift(df["pixel_shift_by_row"], base_width, width))
    df.pop("header_type", None)
    config.update(lidar_mode=lidar_mode, udp_port_lidar=SIM_LIDAR_PORT, udp_port_imu=SIM_IMU_PORT)
    if nested:
        config.update(udp_profile_lidar=profile, udp_profile_imu="LEGACY", azimuth_window=[0, 360000],
                      udp_dest=config.get("udp_dest") or "169.254.0.1")
    sensor.update(initialization_id=init_id, prod_sn=str(serial))
    text = json.dumps(doc, indent=2)
    return text, parse_metadata(text, f"simulated from {path.name}")
