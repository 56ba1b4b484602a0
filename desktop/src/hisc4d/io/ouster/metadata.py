"""Sensor metadata JSON (current nested and legacy flat forms) into one typed SensorInfo.

Stricter than ouster-sdk where its leniency hides a broken file: a half-written data format, an all-zero beam table
and unknown profile names are errors. Every error is one line: `SOURCE: FIELD: what is wrong`.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hisc4d.errors import HiscError, file_error

NESTED_SECTIONS = (
    "sensor_info",
    "beam_intrinsics",
    "imu_intrinsics",
    "lidar_intrinsics",
    "config_params",
    "lidar_data_format",
    "calibration_status",
)
LIDAR_PROFILES = (
    "LEGACY",
    "RNG19_RFL8_SIG16_NIR16",
    "RNG19_RFL8_SIG16_NIR16_DUAL",
    "RNG15_RFL8_NIR8",
    "FUSA_RNG15_RFL8_NIR8_DUAL",
    "RNG15_RFL8_NIR8_DUAL",
    "RNG19_RFL8_SIG16_NIR16_ZONE16",
    "RNG15_RFL8_NIR8_ZONE16",
    "OFF",
)
IMU_PROFILES = ("LEGACY", "ACCEL32_GYRO32_NMEA", "OFF")
DEFAULT_LIDAR_TO_SENSOR = [-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 36.18, 0, 0, 0, 1]
DEFAULT_IMU_TO_SENSOR = [1, 0, 0, 6.253, 0, 1, 0, -11.775, 0, 0, 1, 7.645, 0, 0, 0, 1]
BEAM_ORIGIN_MM_BY_LINE = (("OS-0-", 27.67), ("OS-1-", 15.806), ("OS-2-", 13.762))
BEAM_ORIGIN_MM_OTHER = 12.163
MAX_COLUMNS, MAX_BEAMS = 4096, 256
# Keys of the legacy flat form and the nested section each belongs to.
FLAT_TO_NESTED = {
    "lidar_to_sensor_transform": "lidar_intrinsics",
    "imu_to_sensor_transform": "imu_intrinsics",
    "udp_port_imu": "config_params",
    "udp_port_lidar": "config_params",
    "lidar_mode": "config_params",
    "lidar_origin_to_beam_origin_mm": "beam_intrinsics",
    "beam_altitude_angles": "beam_intrinsics",
    "beam_azimuth_angles": "beam_intrinsics",
    "beam_to_lidar_transform": "beam_intrinsics",
    "prod_line": "sensor_info",
    "status": "sensor_info",
    "prod_pn": "sensor_info",
    "prod_sn": "sensor_info",
    "initialization_id": "sensor_info",
    "build_rev": "sensor_info",
    "build_date": "sensor_info",
    "image_rev": "sensor_info",
}


@dataclass
class SensorInfo:
    """Everything a decoder needs from the metadata; arrays are numpy, transforms 4x4 row-major."""

    source: str
    json_text: str
    nested: bool
    prod_line: str
    serial: int
    init_id: int
    firmware: tuple[int, int, int]
    lidar_mode: str
    fps: int
    columns_per_frame: int
    pixels_per_column: int
    columns_per_packet: int
    pixel_shift_by_row: np.ndarray
    column_window: tuple[int, int]
    lidar_profile: str
    imu_profile: str
    header_type: str
    imu_measurements_per_packet: int
    imu_packets_per_frame: int
    udp_port_lidar: int | None
    udp_port_imu: int | None
    beam_altitude_angles: np.ndarray
    beam_azimuth_angles: np.ndarray
    beam_to_lidar_transform: np.ndarray
    lidar_to_sensor_transform: np.ndarray
    imu_to_sensor_transform: np.ndarray
    lidar_origin_to_beam_origin_mm: float
    extra: dict = field(default_factory=dict)

    @property
    def width(self) -> int:
        return self.columns_per_frame

    @property
    def height(self) -> int:
        return self.pixels_per_column


class _Fields:
    """Typed reads from one JSON object, each error naming the field's full path."""

    def __init__(self, source: str, obj: dict, path: str):
        self.source, self.obj, self.path = source, obj, path

    def fail(self, key: str, what: str) -> HiscError:
        return file_error(self.source, f"{self.path}{key}: {what}")

    def has(self, key: str) -> bool:
        return key in self.obj

    def number(self, key: str, default=None, integer=False):
        if key not in self.obj:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.obj[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(key, f"expected a number, got {json.dumps(v)[:40]}")
        if integer:
            if isinstance(v, float) and not v.is_integer():
                raise self.fail(key, f"expected an integer, got {v}")
            if abs(v) > 9e15:  # beyond that a double no longer counts by ones; no sensor value is near it
                raise self.fail(key, "out of range")
            return int(v)
        return float(v)

    def text(self, key: str, default: str | None = None) -> str:
        if key not in self.obj:
            if default is None:
                raise self.fail(key, "missing")
            return default
        v = self.obj[key]
        if not isinstance(v, str):
            raise self.fail(key, f"expected a string, got {json.dumps(v)[:40]}")
        return v

    def integers(self, key: str, count: int | None = None, default=None) -> np.ndarray:
        v = self.numbers(key, count, default)
        if np.any(np.abs(v) > 1e6) or np.any(v != np.round(v)):
            raise self.fail(key, "expected a list of small integers")
        return v.astype(np.int64)

    def numbers(self, key: str, count: int | None = None, default=None) -> np.ndarray:
        if key not in self.obj:
            if default is None:
                raise self.fail(key, "missing")
            return np.asarray(default, dtype=np.float64)
        v = self.obj[key]
        if not isinstance(v, list) or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in v
        ):
            raise self.fail(key, "expected a list of numbers")
        if count is not None and len(v) != count:
            raise self.fail(key, f"{len(v)} values, expected {count}")
        return np.asarray(v, dtype=np.float64)


def _section(source: str, doc: dict, name: str) -> dict:
    v = doc.get(name, {})
    return v if isinstance(v, dict) else {}


def _nested_form(source: str, doc: dict) -> tuple[dict, bool]:
    present = [s for s in NESTED_SECTIONS if s in doc]
    if len(present) == len(NESTED_SECTIONS):
        return doc, True
    if present:
        missing = next(s for s in NESTED_SECTIONS if s not in doc)
        raise file_error(
            source,
            f"{missing}: missing (the file has {', '.join(present)} of the nested form but not all of it, "
            "and is not the legacy flat form either)",
        )
    nested: dict = {name: {} for name in NESTED_SECTIONS if name != "lidar_data_format"}
    for key, value in doc.items():
        if key in FLAT_TO_NESTED:
            nested[FLAT_TO_NESTED[key]][key] = value
        elif key == "data_format":
            nested["lidar_data_format"] = value
        else:
            nested.setdefault(key, value)
    return nested, False


def _parse_mode(source: str, path: str, mode: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)x(\d+)", mode)
    if not m:
        raise file_error(source, f"{path}lidar_mode: '{mode}' is not of the form COLUMNSxFPS")
    return int(m.group(1)), int(m.group(2))


def _firmware(*revs: str) -> tuple[int, int, int]:
    for rev in revs:
        m = re.search(r"v(\d+)\.(\d+)\.(\d+)", rev or "")
        if m:
            return int(m.group(1)), int(m.group(2)), int(m.group(3))
    return (0, 0, 0)


def _beams_of(prod_line: str) -> int | None:
    m = re.match(r"OS-?\w+-(\d+)", prod_line)
    return int(m.group(1)) if m else None


def _matrix(f: _Fields, key: str, default) -> np.ndarray:
    return f.numbers(key, 16, default).reshape(4, 4)


def parse_metadata(text: str, source: str = "<metadata>") -> SensorInfo:
    """Parses metadata JSON text; raises HiscError naming the source and the field."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise file_error(source, f"not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise file_error(source, "not a JSON object")
    d, nested = _nested_form(source, doc)
    pre = (lambda s: f"{s}.") if nested else (lambda s: "")
    si = _Fields(source, _section(source, d, "sensor_info"), pre("sensor_info"))
    cp = _Fields(source, _section(source, d, "config_params"), pre("config_params"))
    bi = _Fields(source, _section(source, d, "beam_intrinsics"), pre("beam_intrinsics"))
    li = _Fields(source, _section(source, d, "lidar_intrinsics"), pre("lidar_intrinsics"))
    ii = _Fields(source, _section(source, d, "imu_intrinsics"), pre("imu_intrinsics"))
    imu_fmt = _Fields(source, _section(source, d, "imu_data_format"), "imu_data_format.")
    df_name = "lidar_data_format" if nested else "data_format"

    prod_line = si.text("prod_line", "")
    serial_text = si.text("prod_sn", "") if not isinstance(si.obj.get("prod_sn"), int) else str(si.obj["prod_sn"])
    serial = int(serial_text) if serial_text.isdigit() else 0
    init_id = si.number("initialization_id", 0, integer=True)
    if not 0 <= init_id < 1 << 24:
        raise si.fail("initialization_id", f"{init_id} does not fit the packets' 24 bits")
    firmware = _firmware(si.text("image_rev", ""), si.text("build_rev", ""))

    mode = cp.text("lidar_mode", "")
    mode_cols, mode_fps = _parse_mode(source, cp.path, mode) if mode else (None, None)

    df_obj = d.get("lidar_data_format")
    if isinstance(df_obj, dict):
        df = _Fields(source, df_obj, f"{df_name}.")
        width = df.number("columns_per_frame", integer=True)
        height = df.number("pixels_per_column", integer=True)
        cpp = df.number("columns_per_packet", integer=True)
        shift = df.integers("pixel_shift_by_row", height)
        window = df.integers("column_window", 2, [0, width - 1])
        lidar_profile = df.text("udp_profile_lidar", "LEGACY")
        imu_profile = df.text("udp_profile_imu", "LEGACY")
        header_type = df.text("header_type", "FUSA" if lidar_profile == "FUSA_RNG15_RFL8_NIR8_DUAL" else "STANDARD")
        fps = df.number("fps", mode_fps or 0, integer=True)
        for key, value, names in (
            ("udp_profile_lidar", lidar_profile, LIDAR_PROFILES),
            ("udp_profile_imu", imu_profile, IMU_PROFILES),
            ("header_type", header_type, ("STANDARD", "FUSA")),
        ):
            if value not in names:
                raise df.fail(key, f"unknown value '{value}'")
    else:
        # Firmware 1.x has no data format: it follows from the mode and the product line.
        if mode_cols is None:
            raise file_error(source, f"{df_name}: missing, and no lidar_mode to derive it from")
        width, fps = mode_cols, mode_fps
        height = _beams_of(prod_line)
        if height is None or not 0 < height <= MAX_BEAMS:
            raise file_error(source, f"{df_name}: missing, and prod_line '{prod_line}' does not give the beam count")
        cpp = 16
        base = {512: 9, 1024: 18, 2048: 36, 4096: 72}.get(width, 18) // 3
        shift = np.zeros(height, dtype=np.int64)  # ouster-sdk's 64-row pattern, zero-padded
        pattern = np.tile([3 * base, 2 * base, base, 0], 16)[:height]
        shift[: len(pattern)] = pattern
        window = np.array([0, width - 1], dtype=np.int64)
        lidar_profile, imu_profile, header_type = "LEGACY", "LEGACY", "STANDARD"
    # The sizes every Ouster sensor stays within: beyond them the file is damaged, not a bigger sensor.
    for key, value, most in (("columns_per_frame", width, MAX_COLUMNS), ("pixels_per_column", height, MAX_BEAMS),
                             ("columns_per_packet", cpp, width)):
        if value <= 0:
            raise file_error(source, f"{df_name}.{key}: must be positive, got {value}")
        if value > most:
            raise file_error(source, f"{df_name}.{key}: {value} is more than any sensor has ({most})")
    if not (0 <= window[0] < width and 0 <= window[1] < width):
        raise file_error(source, f"{df_name}.column_window: {window.tolist()} outside 0..{width - 1}")
    if mode_cols is not None and mode_cols != width:
        raise file_error(source, f"{df_name}.columns_per_frame: {width} contradicts lidar_mode {mode}")

    altitude = bi.numbers("beam_altitude_angles", height)
    azimuth = bi.numbers("beam_azimuth_angles", height)
    for key, arr in (("beam_altitude_angles", altitude), ("beam_azimuth_angles", azimuth)):
        if not np.any(arr):
            raise bi.fail(key, "all zero (an uncalibrated sensor)")
        if np.any(np.abs(arr) > 360.0):
            raise bi.fail(key, f"holds {arr[np.argmax(np.abs(arr))]}, not an angle in degrees")
    origin_default = next((mm for p, mm in BEAM_ORIGIN_MM_BY_LINE if prod_line.startswith(p)), BEAM_ORIGIN_MM_OTHER)
    origin_mm = bi.number("lidar_origin_to_beam_origin_mm", origin_default)
    beam_default = np.eye(4)
    beam_default[0, 3] = origin_mm
    beam_to_lidar = _matrix(bi, "beam_to_lidar_transform", beam_default.ravel())

    ports = {}
    for key in ("udp_port_lidar", "udp_port_imu"):
        ports[key] = cp.number(key, integer=True) if cp.has(key) else None
        if ports[key] is not None and not 0 <= ports[key] <= 65535:
            raise cp.fail(key, f"{ports[key]} is not a UDP port")
    if ports["udp_port_lidar"] == 0 or cp.obj.get("udp_dest") == "":
        lidar_profile = "OFF"

    return SensorInfo(
        source=source,
        json_text=text,
        nested=nested,
        prod_line=prod_line,
        serial=serial,
        init_id=init_id,
        firmware=firmware,
        lidar_mode=mode or f"{width}x{fps}",
        fps=fps,
        columns_per_frame=width,
        pixels_per_column=height,
        columns_per_packet=cpp,
        pixel_shift_by_row=shift,
        column_window=(int(window[0]), int(window[1])),
        lidar_profile=lidar_profile,
        imu_profile=imu_profile,
        header_type=header_type,
        imu_measurements_per_packet=imu_fmt.number("imu_measurements_per_packet", 0, integer=True),
        imu_packets_per_frame=imu_fmt.number("imu_packets_per_frame", 0, integer=True),
        udp_port_lidar=ports["udp_port_lidar"],
        udp_port_imu=ports["udp_port_imu"],
        beam_altitude_angles=altitude,
        beam_azimuth_angles=azimuth,
        beam_to_lidar_transform=beam_to_lidar,
        lidar_to_sensor_transform=_matrix(li, "lidar_to_sensor_transform", DEFAULT_LIDAR_TO_SENSOR),
        imu_to_sensor_transform=_matrix(ii, "imu_to_sensor_transform", DEFAULT_IMU_TO_SENSOR),
        lidar_origin_to_beam_origin_mm=origin_mm,
    )


def load_metadata(path: str | Path) -> SensorInfo:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise file_error(path, f"cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise file_error(path, "not UTF-8 text") from None
    return parse_metadata(text, str(path))
