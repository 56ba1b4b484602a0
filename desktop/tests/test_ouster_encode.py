"""The simulator's packet encoder is the exact inverse of the decoder, and ouster-sdk reads its pcaps the same."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hisc4d.io.datagram import Datagram
from hisc4d.io.ouster.crc64 import crc64
from hisc4d.io.ouster.encode import (
    ENCODABLE_PROFILES,
    FIRMWARE2_CRC_PLACEHOLDER,
    SIM_IMU_PORT,
    SIM_INIT_ID,
    SIM_LIDAR_PORT,
    SIM_SERIAL,
    encode_legacy_imu_packets,
    encode_lidar_packets,
    quantise_range_mm,
    sensor_info_for_simulation,
)
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.io.ouster.source import DecodeStats, decode, iter_decode_datagrams
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.io.pcap import PcapWriter

FIRMWARE3 = "3_0_1_os-122246000293-128.json"
FIRMWARE2_WINDOWED = "2_5_0_os-992146000760-128.json"


@pytest.fixture(scope="module")
def metadata_dir(ouster_dir):
    return ouster_dir / "metadata"


def _random_frame(rng, h, w, max_range_mm=200_000):
    range_mm = rng.integers(0, max_range_mm, (h, w)).astype(np.uint32)
    range_mm[rng.random((h, w)) < 0.1] = 0
    timestamp_ns = np.uint64(5_000_000_000) + np.arange(w, dtype=np.uint64) * np.uint64(48_828)
    return range_mm, timestamp_ns, np.arange(w, dtype=np.uint16)


def _decode_packets(info, packets, imu_packets=()):
    stats = DecodeStats()
    datagrams = [Datagram(time_ns=i, src_port=SIM_LIDAR_PORT, dst_port=SIM_LIDAR_PORT, payload=p)
                 for i, p in enumerate(packets)]
    datagrams += [Datagram(time_ns=i, src_port=SIM_IMU_PORT, dst_port=SIM_IMU_PORT, payload=p)
                  for i, p in enumerate(imu_packets)]
    return list(iter_decode_datagrams(datagrams, info, stats)), stats


@pytest.mark.parametrize("profile", ENCODABLE_PROFILES)
def test_lidar_round_trip_is_exact(profile, metadata_dir):
    _, info = sensor_info_for_simulation(metadata_dir / FIRMWARE3, "1024x20", profile)
    h, w = info.pixels_per_column, info.columns_per_frame
    rng = np.random.default_rng(1)
    range_mm, ts, mid = _random_frame(rng, h, w)
    status = np.full(w, 0xFFFFFFFF if profile == "LEGACY" else 1, np.uint32)
    status[[5, 700]] = 0  # invalid columns are sent but decode to zeros
    range2 = rng.integers(0, 100_000, (h, w)) if profile.endswith("DUAL") else None
    packets = encode_lidar_packets(info, 4242, ts, mid, range_mm, range2_mm=range2, status=status)
    fmt = make_packet_format(info)
    assert len(packets) == w // info.columns_per_packet
    assert all(len(p) == fmt.lidar_packet_size for p in packets)

    frames, stats = _decode_packets(info, packets)
    assert not stats.rejected
    (frame,) = frames
    valid = status & 1 == 1
    want_range = quantise_range_mm(range_mm, info)
    assert frame.complete and frame.frame_id == 4242
    assert np.array_equal(frame.range[:, valid], want_range[:, valid])
    assert not frame.range[:, ~valid].any()
    assert np.array_equal(frame.timestamp[valid], ts[valid])
    assert np.array_equal(frame.measurement_id[valid], mid[valid])
    assert np.array_equal(frame.status, np.where(valid, status, 0))
    if range2 is not None:
        assert np.array_equal(frame.range2[:, valid], range2[:, valid])
    if profile == "RNG15_RFL8_NIR8":
        assert not np.array_equal(want_range, range_mm)
        assert np.all(want_range % 8 == 0) and np.abs(want_range.astype(int) - range_mm).max() <= 4


def test_header_ids_and_crc(metadata_dir):
    _, info = sensor_info_for_simulation(metadata_dir / FIRMWARE3)
    range_mm, ts, mid = _random_frame(np.random.default_rng(2), info.pixels_per_column, info.columns_per_frame)
    packets = encode_lidar_packets(info, 77, ts, mid, range_mm)
    fmt = make_packet_format(info)
    assert fmt.lidar_has_crc
    for p in packets:
        assert fmt.packet_type(p) == 1 and fmt.frame_id(p) == 77
        assert fmt.init_id(p) == SIM_INIT_ID and fmt.serial(p) == SIM_SERIAL
        assert int.from_bytes(p[-8:], "little") == crc64(p[:-8])
    damaged = bytearray(packets[3])
    damaged[100] ^= 1
    _, stats = _decode_packets(info, packets[:3] + [bytes(damaged)])
    assert stats.rejected == {"lidar.bad_crc": 1}


def test_firmware2_gets_placeholder_and_full_window(metadata_dir):
    assert load_metadata(metadata_dir / FIRMWARE2_WINDOWED).column_window != (0, 1023)
    text, info = sensor_info_for_simulation(metadata_dir / FIRMWARE2_WINDOWED, "2048x10", "RNG15_RFL8_NIR8")
    doc = json.loads(text)
    assert info.column_window == (0, 2047) and info.columns_per_frame == 2048 and info.fps == 10
    assert (info.udp_port_lidar, info.udp_port_imu) == (SIM_LIDAR_PORT, SIM_IMU_PORT)
    assert doc["config_params"]["udp_profile_lidar"] == "RNG15_RFL8_NIR8"
    base = load_metadata(metadata_dir / FIRMWARE2_WINDOWED)
    assert np.array_equal(info.beam_altitude_angles, base.beam_altitude_angles)
    assert np.array_equal(info.lidar_to_sensor_transform, base.lidar_to_sensor_transform)
    assert np.array_equal(info.pixel_shift_by_row, 2 * base.pixel_shift_by_row)
    range_mm, ts, mid = _random_frame(np.random.default_rng(3), 128, 2048)
    packets = encode_lidar_packets(info, 1, ts, mid, range_mm)
    assert all(int.from_bytes(p[-8:], "little") == FIRMWARE2_CRC_PLACEHOLDER for p in packets)
    (frame,), stats = _decode_packets(info, packets)
    assert frame.complete and not stats.rejected


def test_legacy_flat_metadata_is_accepted(metadata_dir):
    _, info = sensor_info_for_simulation(metadata_dir / "3_0_1_os-122246000293-128_legacy.json", "512x20", "LEGACY")
    assert (info.columns_per_frame, info.fps, info.init_id, info.serial) == (512, 20, SIM_INIT_ID, SIM_SERIAL)


def test_range_beyond_field_is_refused(metadata_dir):
    _, info = sensor_info_for_simulation(metadata_dir / FIRMWARE3)
    range_mm, ts, mid = _random_frame(np.random.default_rng(4), 128, 1024)
    range_mm[0, 0] = 1 << 19
    with pytest.raises(ValueError, match="RANGE"):
        encode_lidar_packets(info, 0, ts, mid, range_mm)


def test_imu_round_trip(metadata_dir):
    _, info = sensor_info_for_simulation(metadata_dir / FIRMWARE3)
    rng = np.random.default_rng(5)
    ts = np.arange(50, dtype=np.uint64) * np.uint64(10_000_000) + np.uint64(123)
    accel = rng.normal(0, 3, (50, 3)) + [0, 0, 9.81]
    gyro = rng.normal(0, 1, (50, 3))
    packets = encode_legacy_imu_packets(ts, accel, gyro)
    assert all(len(p) == 48 for p in packets)
    batches, stats = _decode_packets(info, [], packets)
    assert stats.imu_packets == 50 and not stats.rejected
    assert np.array_equal(np.concatenate([b.ts for b in batches]), ts)
    np.testing.assert_allclose(np.concatenate([b.accel for b in batches]), accel, rtol=3e-7, atol=1e-6)
    np.testing.assert_allclose(np.concatenate([b.gyro for b in batches]), gyro, rtol=3e-7, atol=1e-7)


@pytest.mark.parametrize("profile", ENCODABLE_PROFILES)
def test_ouster_sdk_decodes_encoded_pcap_to_our_points(profile, metadata_dir, tmp_path):
    pcap_mod = pytest.importorskip("ouster.sdk.pcap")
    core = pytest.importorskip("ouster.sdk.core")
    text, info = sensor_info_for_simulation(metadata_dir / FIRMWARE3, "1024x20", profile)
    meta_path, pcap_path = tmp_path / "ouster.json", tmp_path / "sim.pcap"
    meta_path.write_text(text)
    rng = np.random.default_rng(6)
    h, w = info.pixels_per_column, info.columns_per_frame
    with PcapWriter(pcap_path, mtu=1500) as writer:
        for k in range(2):
            range_mm, ts, mid = _random_frame(rng, h, w, 120_000)
            ts = ts + np.uint64(k * 50_000_000)
            reflectivity = rng.integers(0, 256, (h, w))
            for i, p in enumerate(encode_lidar_packets(info, 10 + k, ts, mid, range_mm, reflectivity=reflectivity)):
                writer.write(int(ts[0]) + i * 1000, SIM_LIDAR_PORT, SIM_LIDAR_PORT, p)
            imu = encode_legacy_imu_packets(ts[:1], [[0.1, -0.2, 9.8]], [[0.01, 0.02, 0.03]])
            writer.write(int(ts[0]) + 500, SIM_IMU_PORT, SIM_IMU_PORT, imu[0])
    ours = decode(pcap_path, meta_path)
    with pytest.warns(FutureWarning):
        source = pcap_mod.PcapScanSource(str(pcap_path), meta=[str(meta_path)])
    sdk_frames = [frames[0] for frames in source]
    lut = core.XYZLut(source.sensor_info[0], use_extrinsics=False)
    our_lut = make_xyz_lut(info)
    assert [f.frame_id for f in ours.frames] == [f.frame_id for f in sdk_frames] == [10, 11]
    for a, b in zip(ours.frames, sdk_frames):
        assert np.array_equal(a.range, b.field(core.ChanField.RANGE))
        assert np.array_equal(a.timestamp, b.timestamp)
        assert np.array_equal(a.status, b.status)
        assert np.abs(cartesian(a.range, our_lut) - lut(b)).max() == 0.0
    assert ours.stats.imu_packets == 2
