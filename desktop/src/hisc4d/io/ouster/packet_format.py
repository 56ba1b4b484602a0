"""Sizes and field positions of every Ouster packet profile, in one table (as ouster-sdk's packet-format layer).

A pixel field is read as the little-endian u64 at `offset` within the pixel, masked, then shifted right by
`shift` (a negative shift moves left: low-bandwidth ranges count 8 mm units).
"""

from __future__ import annotations

from dataclasses import dataclass

from hisc4d.errors import file_error
from hisc4d.io.ouster.metadata import SensorInfo


@dataclass(frozen=True)
class Field:
    offset: int
    mask: int
    shift: int = 0


@dataclass(frozen=True)
class Profile:
    pixel_size: int
    fields: dict  # name -> Field; RANGE always, RANGE2 for dual returns


def _bits(start: int, size: int, upshift: int = 0) -> Field:
    return Field(start // 8, ((1 << size) - 1) << (start % 8), start % 8 - upshift)


LIDAR_PROFILES: dict[str, Profile] = {
    "LEGACY": Profile(12, {"RANGE": _bits(0, 20), "REFLECTIVITY": _bits(32, 8), "SIGNAL": _bits(48, 16),
                           "NEAR_IR": _bits(64, 16)}),
    "RNG19_RFL8_SIG16_NIR16": Profile(12, {"RANGE": _bits(0, 19), "REFLECTIVITY": _bits(32, 8),
                                           "SIGNAL": _bits(48, 16), "NEAR_IR": _bits(64, 16)}),
    "RNG19_RFL8_SIG16_NIR16_DUAL": Profile(16, {"RANGE": _bits(0, 19), "REFLECTIVITY": _bits(24, 8),
                                                "RANGE2": _bits(32, 19), "REFLECTIVITY2": _bits(56, 8),
                                                "SIGNAL": _bits(64, 16), "SIGNAL2": _bits(80, 16),
                                                "NEAR_IR": _bits(96, 16)}),
    "RNG15_RFL8_NIR8": Profile(4, {"RANGE": _bits(0, 15, 3), "REFLECTIVITY": _bits(16, 8),
                                   "NEAR_IR": _bits(24, 8, 4)}),
    "FUSA_RNG15_RFL8_NIR8_DUAL": Profile(8, {"RANGE": _bits(0, 15, 3), "REFLECTIVITY": _bits(16, 8),
                                             "NEAR_IR": _bits(24, 8, 4), "RANGE2": _bits(32, 15, 3),
                                             "REFLECTIVITY2": _bits(48, 8)}),
    "RNG15_RFL8_NIR8_DUAL": Profile(8, {"RANGE": _bits(0, 15, 3), "REFLECTIVITY": _bits(16, 8),
                                        "NEAR_IR": _bits(24, 8, 4), "RANGE2": _bits(32, 15, 3),
                                        "REFLECTIVITY2": _bits(48, 8)}),
    "RNG19_RFL8_SIG16_NIR16_ZONE16": Profile(12, {"RANGE": _bits(0, 19), "REFLECTIVITY": _bits(32, 8),
                                                  "SIGNAL": _bits(48, 16), "NEAR_IR": _bits(64, 16)}),
    "RNG15_RFL8_NIR8_ZONE16": Profile(8, {"RANGE": _bits(0, 15, 3), "REFLECTIVITY": _bits(16, 8),
                                          "NEAR_IR": _bits(24, 8, 4)}),
    "OFF": Profile(0, {}),
}

PACKET_HEADER = 32          # every profile but LEGACY
PACKET_FOOTER = 32          # every profile but LEGACY; its last 8 bytes hold the CRC on firmware 3
COLUMN_HEADER = 12          # u64 timestamp, u16 measurement_id, u16 status
LEGACY_COLUMN_HEADER = 16   # u64 timestamp, u16 measurement_id, u16 frame_id, u32 encoder
LEGACY_COLUMN_FOOTER = 4    # u32 status
LEGACY_IMU_SIZE = 48
ACCEL32_IMU_NMEA = 100      # NMEA block after the header of an ACCEL32_GYRO32_NMEA packet
ACCEL32_IMU_RECORD = 36     # u64 ts, u16 measurement_id, u16 status, 3 f32 accel, 3 f32 gyro
PACKET_TYPE_LIDAR, PACKET_TYPE_IMU = 1, 2
CRC_PLACEHOLDERS = (0, 0xDEADBEEF0000C0DE)  # what firmware 2.x and pre-release 3.x leave in the CRC slot


@dataclass(frozen=True)
class PacketFormat:
    profile: str
    imu_profile: str
    legacy: bool
    fusa_header: bool
    pixels_per_column: int
    columns_per_packet: int
    pixel_size: int
    packet_header: int
    column_header: int
    column_footer: int
    packet_footer: int
    column_size: int
    lidar_packet_size: int
    imu_packet_size: int
    imu_measurements: int
    fields: dict
    max_frame_id: int
    lidar_has_crc: bool
    imu_has_crc: bool

    # Header accessors take the packet as bytes.
    def frame_id(self, p: bytes) -> int:
        if self.legacy:
            return p[10] | p[11] << 8
        if self.fusa_header:
            return int.from_bytes(p[4:8], "little")
        return p[2] | p[3] << 8

    def init_id(self, p: bytes) -> int:
        if self.legacy:
            return 0
        return int.from_bytes(p[1:4] if self.fusa_header else p[4:7], "little")

    def serial(self, p: bytes) -> int:
        if self.legacy:
            return 0
        return int.from_bytes(p[11:16] if self.fusa_header else p[7:12], "little")

    def packet_type(self, p: bytes) -> int:
        return p[0] if self.fusa_header else p[0] | p[1] << 8

    def first_measurement_id(self, p: bytes) -> int:
        o = self.packet_header + 8
        return p[o] | p[o + 1] << 8

    def frame_id_diff(self, current: int, other: int) -> int:
        """other - current, wrapped into [-max/2, max/2] so that frame ids may roll over."""
        span = self.max_frame_id + 1
        d = (other - current) % span
        return d - span if d > span // 2 else d


def make_packet_format(info: SensorInfo) -> PacketFormat:
    profile = LIDAR_PROFILES[info.lidar_profile]
    legacy = info.lidar_profile == "LEGACY"
    fusa = info.header_type == "FUSA" and not legacy
    h, cpp = info.pixels_per_column, info.columns_per_packet
    col_header = LEGACY_COLUMN_HEADER if legacy else COLUMN_HEADER
    col_footer = LEGACY_COLUMN_FOOTER if legacy else 0
    pkt_header = 0 if legacy else PACKET_HEADER
    pkt_footer = 0 if legacy else PACKET_FOOTER
    column_size = col_header + h * profile.pixel_size + col_footer
    lidar_size = 0 if info.lidar_profile == "OFF" else pkt_header + cpp * column_size + pkt_footer
    if lidar_size > 65535:
        raise file_error(info.source, f"a {info.lidar_profile} packet of {h} beams x {cpp} columns is {lidar_size} "
                                      "bytes, more than a UDP datagram holds")
    if info.imu_profile == "LEGACY":
        imu_size, imu_n = LEGACY_IMU_SIZE, 1
    elif info.imu_profile == "ACCEL32_GYRO32_NMEA":
        imu_n = info.imu_measurements_per_packet
        imu_size = PACKET_HEADER + ACCEL32_IMU_NMEA + imu_n * ACCEL32_IMU_RECORD + PACKET_FOOTER
    else:
        imu_size, imu_n = 0, 0
    return PacketFormat(
        profile=info.lidar_profile,
        imu_profile=info.imu_profile,
        legacy=legacy,
        fusa_header=fusa,
        pixels_per_column=h,
        columns_per_packet=cpp,
        pixel_size=profile.pixel_size,
        packet_header=pkt_header,
        column_header=col_header,
        column_footer=col_footer,
        packet_footer=pkt_footer,
        column_size=column_size,
        lidar_packet_size=lidar_size,
        imu_packet_size=imu_size,
        imu_measurements=imu_n,
        fields=profile.fields,
        max_frame_id=0xFFFFFFFF if fusa else 0xFFFF,
        # Firmware 3 writes a CRC into every packet with the standard 32-byte header and footer.
        lidar_has_crc=info.lidar_profile not in ("LEGACY", "OFF") and not fusa and info.firmware[0] >= 3,
        imu_has_crc=info.imu_profile == "ACCEL32_GYRO32_NMEA" and not fusa and info.firmware[0] >= 3,
    )
