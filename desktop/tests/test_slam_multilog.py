"""A device session of several rotated logs (capture-0000.lcm, capture-0001.lcm, ...) reads as one recording in
the SLAM's scan reader, its IMU reader and hisc-odom: made from the first seconds of the shared simulated capture's
capture.lcm, split into three files at events inside a frame, each file starting with the metadata as the device's
do. A truncated middle file ends everything at its damage, with one line naming it."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import lcm
import numpy as np
import pytest

from hisc4d.errors import HiscError
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.io.ouster.source import lcm_metadata
from hisc4d.msgs import raw_packet_t
from hisc4d.slam.odometry import odometry_executable, run_odometry
from hisc4d.slam.scans import ScanReader, find_capture, read_imu
from hisc4d.slam.trajectory import read_tum

SECONDS = 3.0


def _write(path: Path, events: list) -> None:
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for ev in events:
        log.write_event(ev.timestamp, ev.channel, ev.data)
    log.close()


def _cut_events(capture_lcm: Path, seconds: float) -> list:
    log = lcm.EventLog(str(capture_lcm), "r")
    events = []
    for ev in log:
        if events and ev.timestamp - events[0].timestamp > seconds * 1e6:
            break
        events.append(ev)
    log.close()
    return events


def _frame_id(ev, fmt) -> int:
    return fmt.frame_id(bytes(raw_packet_t.decode(ev.data).data))


def _splits_inside_frames(events: list, fmt, fractions: tuple[float, ...]) -> list[int]:
    """Event indices near the fractions of the log where the lidar packets before and after share a frame."""
    lidar = [i for i, ev in enumerate(events) if ev.channel == "OUSTER_LIDAR"]
    splits = []
    for f in fractions:
        k = int(f * len(lidar))
        while _frame_id(events[lidar[k - 1]], fmt) != _frame_id(events[lidar[k]], fmt):
            k += 1
        splits.append(lidar[k])
    return splits


@pytest.fixture(scope="module")
def logs(sim_gym20, tmp_path_factory) -> dict:
    """single/capture.lcm and the same events as session/capture-000{0,1,2}.lcm."""
    root = tmp_path_factory.mktemp("multilog")
    events = _cut_events(sim_gym20 / "capture.lcm", SECONDS)
    single = root / "single"
    single.mkdir()
    _write(single / "capture.lcm", events)
    fmt = make_packet_format(lcm_metadata(single / "capture.lcm"))
    meta = events[0]
    assert meta.channel == "OUSTER_METADATA"
    splits = _splits_inside_frames(events, fmt, (0.4, 0.7))
    session = root / "session"
    session.mkdir()
    for n, (a, b) in enumerate(zip([1, *splits], [*splits, len(events)])):
        _write(session / f"capture-{n:04d}.lcm", [meta, *events[a:b]])
    straddling = [_frame_id(events[s], fmt) for s in splits]
    return {"root": root, "single": single, "session": session, "straddling": straddling}


@pytest.fixture(scope="module")
def single_scans(logs) -> list:
    return list(ScanReader(find_capture(logs["single"])).read())


def _same_scans(a: list, b: list) -> None:
    assert [s.frame_id for s in a] == [s.frame_id for s in b]
    for x, y in zip(a, b):
        assert x.end_time == y.end_time and x.complete == y.complete
        assert np.array_equal(x.xyz, y.xyz)
        assert np.array_equal(x.column_times, y.column_times, equal_nan=True)


def test_a_session_folder_is_all_its_logs_in_order(logs):
    files = find_capture(logs["session"])
    assert files.is_log and [p.name for p in files.lidar] == [f"capture-{n:04d}.lcm" for n in range(3)]
    assert files.name.endswith("capture-0002.lcm (3 files)")


def test_scans_of_the_split_session_are_those_of_the_single_log(logs, single_scans):
    reader = ScanReader(find_capture(logs["session"]))
    split = list(reader.read())
    assert reader.damage is None
    assert len(single_scans) >= 55
    _same_scans(split, single_scans)
    by_id = {s.frame_id: s for s in split}
    assert all(by_id[f].complete for f in logs["straddling"])


def test_scans_chosen_by_end_time_are_found_in_every_file(logs, single_scans):
    ids = set(logs["straddling"]) | {single_scans[3].frame_id, single_scans[-3].frame_id}
    chosen = [s for s in single_scans if s.frame_id in ids]
    got = list(ScanReader(find_capture(logs["session"])).read(np.array([s.end_time for s in chosen])))
    _same_scans(got, chosen)


def test_imu_of_the_split_session_is_that_of_the_single_log(logs):
    def imu(folder):
        files = find_capture(folder)
        return read_imu(folder, files, ScanReader(files).info)

    a, b = imu(logs["single"]), imu(logs["session"])
    assert a.times[-1] - a.times[0] > 0.9 * SECONDS
    assert np.array_equal(a.times, b.times) and np.array_equal(a.accel, b.accel) and np.array_equal(a.gyro, b.gyro)


@pytest.fixture(scope="module")
def single_odometry(logs):
    return run_odometry(logs["single"], find_capture(logs["single"]), logs["root"] / "single.tum")


def test_odometry_of_the_split_session_is_that_of_the_single_log(logs, single_odometry):
    split = run_odometry(logs["session"], find_capture(logs["session"]), logs["root"] / "session.tum")
    assert len(single_odometry.times) >= 40
    assert np.array_equal(split.times, single_odometry.times)
    assert np.array_equal(split.poses, single_odometry.poses)


@pytest.fixture(scope="module")
def truncated(logs) -> Path:
    """The session with its middle file cut inside an event."""
    folder = logs["root"] / "truncated"
    shutil.copytree(logs["session"], folder)
    middle = folder / "capture-0001.lcm"
    data = middle.read_bytes()
    middle.write_bytes(data[: len(data) * 3 // 5])
    return folder


def test_a_truncated_middle_file_names_it_and_keeps_the_poses_before_it(logs, truncated, single_odometry):
    out = logs["root"] / "truncated.tum"
    files = find_capture(truncated).lidar
    proc = subprocess.run([str(odometry_executable()), *[a for f in files for a in ("--log", str(f))], "-o",
                           str(out)], capture_output=True, text=True)
    assert proc.returncode == 1
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"hisc-odom: error: {files[1]}: truncated or damaged after event ")
    kept = read_tum(out)
    first_file_end = max(s.end_time for s in ScanReader(find_capture(files[0])).read())
    assert kept.times[-1] > first_file_end + 0.1  # the whole frames of the damaged file count
    assert kept.times[-1] < single_odometry.times[-1] - 0.5  # nothing of the file after it
    n = len(kept.times)
    assert np.array_equal(kept.times, single_odometry.times[:n])
    assert np.array_equal(kept.poses[:-1], single_odometry.poses[: n - 1])  # the last scan was cut short
    with pytest.raises(HiscError, match="hisc-odom failed on .*capture-0000.lcm .. .*capture-0002.lcm"):
        run_odometry(truncated, find_capture(truncated), logs["root"] / "truncated2.tum")
    assert not (logs["root"] / "truncated2.tum").exists()


def test_scans_of_a_truncated_middle_file_end_at_its_damage(logs, truncated, single_scans):
    reader = ScanReader(find_capture(truncated))
    got = list(reader.read())
    assert reader.damage.startswith(f"{truncated / 'capture-0001.lcm'}: truncated or damaged after event ")
    assert 0 < len(got) < len(single_scans)
    _same_scans(got[:-1], single_scans[: len(got) - 1])
