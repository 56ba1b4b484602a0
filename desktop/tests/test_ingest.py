"""Opening captures: the device's log (one file or a session of several), a folder without the device (pcap +
metadata + BVH files told apart by capture.json or arguments), damaged logs, and the pieces they are made of."""

from __future__ import annotations

import itertools
import json
import os
import shutil
from pathlib import Path

import lcm
import numpy as np
import pytest

from hisc4d.capture import Trajectory, open_capture, read_tum, write_tum
from hisc4d.capture.performer import unwrap_u32
from hisc4d.errors import HiscError



@pytest.fixture(scope="module")
def sim_capture(sim_gym20) -> Path:
    return sim_gym20


@pytest.fixture(scope="module")
def capture(sim_capture):
    return open_capture(sim_capture)


def test_unwrap_u32_reads_a_negative_start_and_wraps():
    c = np.array([2 ** 32 - 2, 2 ** 32 - 1, 0, 1, 3], np.int64)
    assert unwrap_u32(c).tolist() == [-2, -1, 0, 1, 3]
    c = np.array([2 ** 31 - 2, 2 ** 31 - 1, 2 ** 31 + 1])  # counting up through 2^31 is no wrap
    assert unwrap_u32(c).tolist() == [2 ** 31 - 2, 2 ** 31 - 1, 2 ** 31 + 1]


def test_both_performers_with_their_frame_counters(sim_capture, capture):
    gt = np.load(sim_capture / "gt.npz")
    assert capture.kind == "device" and set(capture.performers) == {"wearer", "second"}
    for role, p in capture.performers.items():
        assert p.avatar == role and p.bvh.motion.shape == (p.frames, 59 * 6)
        # times from the suit's counter: gaps where frames were dropped, none repeated
        steps = np.round(np.diff(p.mocap_time_s) * 100).astype(int)
        assert steps.min() == 1 and p.dropped_frames() == int((steps - 1).sum()) > 0
        off, rate = gt[f"{role}_mocap_clock"]
        # the suit's first frame is the one sampled at LiDAR time 0 or just after
        assert 0 <= off + rate * p.mocap_time_s[0] < 0.02 + 0.01 * 30
        h = p.hips_height_m()
        assert 0.7 < np.median(h) < 1.2
        assert p.receive_host_ns is not None and (np.diff(p.receive_host_ns) > -0.1e9).all()


def test_imu_and_metadata(capture):
    imu = capture.imu()
    assert len(imu.ts) > 1000 and (np.diff(imu.ts.astype(np.int64)) > 0).all()
    g = np.linalg.norm(imu.accel[:50].mean(0))
    assert 9.6 < g < 10.0
    assert capture.info.columns_per_frame == 1024 and capture.info.fps == 20


def test_scans_stream_with_column_times_and_points(sim_capture, capture):
    gt = np.load(sim_capture / "gt.npz")
    t0 = float(gt["sensor_clock_start_ns"]) * 1e-9
    scans = list(itertools.islice(capture.scans(), 3))
    assert [s.index for s in scans] == [0, 1, 2]
    assert [s.frame_id for s in scans] == gt["frame_id"][:3].tolist()
    for s, times in zip(scans, gt["frame_column_times_s"][:3]):
        assert np.allclose(s.column_times_s, times + t0, atol=1e-8)
        pts, pt = s.points(min_range_m=0.5)
        assert pts.shape[0] > 50000 and pts.shape == (pt.size, 3)
        assert (np.linalg.norm(pts, axis=1) > 0.5).all()
    later = next(capture.scans(start=10, stop=11))
    assert later.index == 10 and later.frame_id == gt["frame_id"][10]


def test_a_folder_without_the_device(sim_capture, tmp_path):
    for name in ("ouster.pcap", "ouster.json"):
        os.symlink(sim_capture / name, tmp_path / name)
    shutil.copy(sim_capture / "wearer.bvh", tmp_path / "a.bvh")
    shutil.copy(sim_capture / "second.bvh", tmp_path / "b.bvh")
    with pytest.raises(HiscError, match="which BVH is the wearer's"):
        open_capture(tmp_path)
    cap = open_capture(tmp_path, wearer="a.bvh", second="b.bvh")
    assert cap.kind == "pcap" and cap.performers["wearer"].avatar == "a.bvh"
    (tmp_path / "capture.json").write_text(json.dumps({"wearer": "b.bvh", "second": "a.bvh"}))
    cap = open_capture(tmp_path)
    assert cap.performers["wearer"].avatar == "b.bvh" and cap.performers["second"].avatar == "a.bvh"
    cap = open_capture(tmp_path, wearer="a.bvh", second="b.bvh")  # arguments over the file
    assert cap.performers["wearer"].avatar == "a.bvh"
    scan = next(cap.scans())
    assert scan.xyz.shape == (128, 1024, 3) and scan.complete
    with pytest.raises(HiscError, match="nope.bvh: no such BVH file"):
        open_capture(tmp_path, wearer="nope.bvh")


def copy_events(src: Path, dst: Path, start: int, stop: int, extra=()) -> None:
    """Events start..stop of a log into a new one, then the (channel, bytes) of extra."""
    r = lcm.EventLog(str(src), "r")
    w = lcm.EventLog(str(dst), "w", overwrite=True)
    for k in itertools.count():
        ev = r.read_next_event()
        if ev is None or k >= stop:
            break
        if k >= start:
            w.write_event(ev.timestamp, ev.channel, ev.data)
    for channel, data in extra:
        w.write_event(0, channel, data)
    r.close()
    w.close()


def test_a_session_of_several_log_files_reads_as_one(sim_capture, tmp_path):
    one, many = tmp_path / "one", tmp_path / "many"
    one.mkdir()
    many.mkdir()
    copy_events(sim_capture / "capture.lcm", one / "capture.lcm", 0, 9000)
    copy_events(sim_capture / "capture.lcm", many / "capture-0000.lcm", 0, 4000)
    copy_events(sim_capture / "capture.lcm", many / "capture-0001.lcm", 4000, 9000)
    a, b = open_capture(one), open_capture(many)
    for role in ("wearer", "second"):
        assert np.array_equal(a.performers[role].mocap_time_s, b.performers[role].mocap_time_s)
    assert [s.frame_id for s in a.scans()] == [s.frame_id for s in b.scans()]
    # the manifest's order wins over the names'
    (many / "manifest.json").write_text(json.dumps({"files": ["capture-0001.lcm", "capture-0000.lcm"]}))
    c = open_capture(many)
    assert c.performers["wearer"].mocap_time_s[0] == a.performers["wearer"].mocap_time_s[0]  # sorted by counter
    (many / "manifest.json").write_text(json.dumps({"files": ["capture-0002.lcm"]}))
    with pytest.raises(HiscError, match="capture-0002.lcm"):
        open_capture(many)


def test_a_truncated_log_warns_once_with_the_byte_offset_and_keeps_what_came_before(sim_capture, tmp_path):
    full = open_capture(sim_capture)
    size = (sim_capture / "capture.lcm").stat().st_size
    cut = size // 3 + 12345
    with open(sim_capture / "capture.lcm", "rb") as src, open(tmp_path / "capture.lcm", "wb") as dst:
        dst.write(src.read(cut))
    warnings = []
    cap = open_capture(tmp_path, warn=warnings.append)
    assert len(warnings) == 1
    assert str(tmp_path / "capture.lcm") in warnings[0] and "byte" in warnings[0] and f"of {cut}" in warnings[0]
    offset = int(warnings[0].split("byte ")[1].split()[0])
    assert cut - 300_000 < offset <= cut  # the last whole event ends within one event of the cut
    w, w_full = cap.performers["wearer"], full.performers["wearer"]
    n = w.frames
    assert 0.2 * w_full.frames < n < 0.5 * w_full.frames
    assert np.array_equal(w.bvh.motion, w_full.bvh.motion[:n])
    scans = list(cap.scans())
    assert len(warnings) == 1  # the scans' pass does not repeat it
    assert [s.frame_id for s in scans[:-1]] == [s.frame_id for s in itertools.islice(full.scans(), len(scans) - 1)]


def test_garbage_is_one_clear_error(tmp_path):
    (tmp_path / "capture.lcm").write_bytes(os.urandom(5000))
    with pytest.raises(HiscError, match="capture.lcm"):
        open_capture(tmp_path, warn=lambda m: None)
    with pytest.raises(HiscError, match="not a capture folder"):
        open_capture(tmp_path / "missing")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(HiscError, match="neither an LCM log"):
        open_capture(empty)


def test_tum_round_trip_and_bad_lines(tmp_path):
    t = Trajectory(1234.0 + np.arange(5) * 0.05, np.arange(15.0).reshape(5, 3),
                   np.tile([0.0, 0.0, 0.0, 1.0], (5, 1)))
    write_tum(t, tmp_path / "t.tum")
    back = read_tum(tmp_path / "t.tum")
    assert np.allclose(back.times_s, t.times_s, atol=1e-9) and np.allclose(back.positions, t.positions)
    (tmp_path / "bad.tum").write_text("# t x y z qx qy qz qw\n1.0 2 3 4 0 0 0 1\n2.0 2 3\n")
    with pytest.raises(HiscError, match="bad.tum: line 3: 3 values"):
        read_tum(tmp_path / "bad.tum")


def test_odometry_poses_and_sync_events_of_the_device(sim_capture, tmp_path):
    from hisc4d.msgs import CHANNEL_ODOMETRY, CHANNEL_SYNC, odometry_pose_t, sync_event_t

    extra = []
    for k in range(12):
        o = odometry_pose_t()
        o.sensor_time_ns = 1_234_000_000_000 + 50_000_000 * (k + 1)
        o.frame_id = k
        o.position = [0.1 * k, 0.0, 1.5]
        o.orientation = [np.cos(0.1), 0.0, 0.0, np.sin(0.1)]  # w, x, y, z: 0.2 rad about z
        o.velocity = [2.0, 0.0, 0.0]
        o.state = o.STATE_TRACKING
        extra.append((CHANNEL_ODOMETRY, o.encode()))
    s = sync_event_t()
    s.stream, s.kind, s.peak_time_ns, s.peak_height, s.prominence, s.fit_stderr_ns = "lidar", 1, 1_237_073_700_000, \
        0.23, 0.45, 800.0
    extra.append((CHANNEL_SYNC, s.encode()))
    copy_events(sim_capture / "capture.lcm", tmp_path / "capture.lcm", 0, 3000, extra)
    cap = open_capture(tmp_path, warn=lambda m: None)
    odo = cap.odometry
    assert len(odo) == 12 and odo.times_s[0] == pytest.approx(1234.05) and np.allclose(odo.positions[3], [0.3, 0, 1.5])
    assert np.allclose(odo.quaternions[0], [0, 0, np.sin(0.1), np.cos(0.1)])  # scipy's x, y, z, w
    ev = cap.sync_events[0]
    assert ev["stream"] == "lidar" and ev["kind"] == "end" and ev["peak_time_s"] == pytest.approx(1237.0737)
    assert ev["fit_stderr_s"] == pytest.approx(8e-7)
