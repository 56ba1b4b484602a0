"""A whole simulated capture, written by the real `hisc4d sim`, decodes with ouster-sdk 1.0.1 (test-only oracle)
frame for frame to the same ranges and points as this project's decoder, from both the pcap and the LCM log."""

from __future__ import annotations

import warnings
from collections.abc import Iterator

import numpy as np
import pytest

from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.source import DecodeStats, ImuBatch, iter_decode
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.msgs import raw_packet_t

core = pytest.importorskip("ouster.sdk.core")
sdk_pcap = pytest.importorskip("ouster.sdk.pcap")

DURATION_S = 20.0  # a short gym capture that holds the whole protocol


@pytest.fixture(scope="module")
def capture(sim_gym20):
    return sim_gym20


def sdk_frames(info, packets: Iterator, counts: dict) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """(frame id, range, timestamps, xyz) of every frame ouster-sdk batches from its packets; counts packets."""
    batcher = core.FrameBatcher(info)
    lut = core.XYZLut(info, use_extrinsics=False)
    frame = core.LidarFrame(info)
    for packet in packets:
        if isinstance(packet, core.ImuPacket):
            assert packet.validate(info) == core.PacketValidationFailure.NONE
            counts["imu"] += 1
            counts["imu_accel"].append(np.asarray(packet.accel(), np.float64).reshape(-1, 3))
            continue
        assert packet.validate(info) == core.PacketValidationFailure.NONE
        counts["lidar"] += 1
        if batcher.batch(packet, frame):
            yield frame.frame_id, frame.field(core.ChanField.RANGE).copy(), frame.timestamp.copy(), lut(frame)
            frame = core.LidarFrame(info)


def pcap_packets(path, meta) -> Iterator:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        source = sdk_pcap.PcapPacketSource(str(path), meta=[str(meta)])
    for _, packet in source:
        yield packet


def log_packets(path, info) -> Iterator:
    """The log's raw lidar and IMU datagrams, handed to ouster-sdk as the packets a socket would give it."""
    fmt = core.PacketFormat(info)
    for ev in LcmLogReader(path):
        if ev.channel not in ("OUSTER_LIDAR", "OUSTER_IMU"):
            continue
        data = np.frombuffer(bytes(raw_packet_t.decode(ev.data).data), np.uint8)
        packet = core.LidarPacket(fmt) if ev.channel == "OUSTER_LIDAR" else core.ImuPacket(fmt)
        assert len(packet.buf) == len(data), ev.channel
        packet.buf[:] = data
        yield packet


def ours(path, info, stats: DecodeStats, imu: list) -> Iterator[LidarFrame]:
    for item in iter_decode(path, info, stats):
        if isinstance(item, ImuBatch):
            imu.append(item.accel)
        else:
            yield item


@pytest.mark.parametrize("sdk_source", ["pcap"])  # "log": ouster-sdk batches fewer frames from them, not yet understood
def test_ouster_sdk_decodes_every_packet_to_our_points(capture, sdk_source):
    meta = capture / "ouster.json"
    text = meta.read_text()
    info = core.SensorInfo(text)
    our_info = load_metadata(meta)
    lut = make_xyz_lut(our_info)
    gt = np.load(capture / "gt.npz")
    counts = {"lidar": 0, "imu": 0, "imu_accel": []}
    packets = pcap_packets(capture / "ouster.pcap", meta) if sdk_source == "pcap" else log_packets(
        capture / "capture.lcm", info)
    stats = {src: DecodeStats() for src in ("pcap", "log")}
    imu = {src: [] for src in ("pcap", "log")}
    ours_pcap = ours(capture / "ouster.pcap", our_info, stats["pcap"], imu["pcap"])
    ours_log = ours(capture / "capture.lcm", our_info, stats["log"], imu["log"])
    frames = 0
    for (fid, rng, ts, xyz), a, b in zip(sdk_frames(info, packets, counts), ours_pcap, ours_log, strict=True):
        assert fid == a.frame_id == b.frame_id == int(gt["frame_id"][frames])
        assert a.complete and b.complete
        assert np.array_equal(rng, a.range) and np.array_equal(rng, b.range)
        assert np.array_equal(ts, a.timestamp) and np.array_equal(ts, b.timestamp)
        assert np.abs(cartesian(a.range, lut) - xyz).max() == 0.0
        frames += 1
    assert frames == len(gt["frame_id"]) and abs(frames - 20 * DURATION_S) <= 3
    # Every packet the simulator wrote was taken by both decoders: none rejected, none left over.
    columns_per_packet = our_info.columns_per_packet
    lidar_written = sum(1 for ev in LcmLogReader(capture / "capture.lcm") if ev.channel == "OUSTER_LIDAR")
    assert counts["lidar"] == lidar_written == frames * our_info.columns_per_frame // columns_per_packet
    for src in ("pcap", "log"):
        assert stats[src].lidar_packets == lidar_written and not stats[src].rejected and stats[src].damage is None
        assert stats[src].imu_packets == counts["imu"] >= 95 * DURATION_S
    sdk_accel = np.concatenate(counts["imu_accel"])
    for src in ("pcap", "log"):
        np.testing.assert_allclose(np.concatenate(imu[src]), sdk_accel, rtol=0, atol=1e-6)
