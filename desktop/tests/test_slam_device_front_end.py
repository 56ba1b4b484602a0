"""`hisc4d map` on a device session takes the live odometry the device logged (ODOMETRY) as its front end when it
is usable, and runs hisc-odom otherwise; and its worker pool gives the serial run's keyframes and loops.

The session: the first 12 s of the shared simulated gym capture's log with an ODOMETRY event after each scan, as
hisc-capture's live thread publishes them. Their poses are hisc-odom's of the same log (the live thread runs the
same estimator on the same scans; on the demo's real device session the two agree to the nanosecond and in
every pose, docs/refine.md, SLAM), thinned or marked lost where a test needs the live thread behind or lost.
"""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import lcm
import numpy as np
import pytest
from scipy.spatial import cKDTree

from hisc4d.cli.main import main
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.io.ouster.source import lcm_metadata
from hisc4d.msgs import odometry_pose_t, raw_packet_t
from hisc4d.slam.device_odometry import LoggedOdometry, check_usable
from hisc4d.slam.odometry import odometry_executable
from hisc4d.slam.scan_context import ScanContextParams, loop_candidates
from hisc4d.slam.trajectory import read_tum

SECONDS = 12.0
TRACKING, LOST = odometry_pose_t.STATE_TRACKING, odometry_pose_t.STATE_LOST


def _events(capture_lcm: Path, seconds: float) -> list:
    log = lcm.EventLog(str(capture_lcm), "r")
    events = []
    for ev in log:
        if events and ev.timestamp - events[0][0] > seconds * 1e6:
            break
        events.append((ev.timestamp, ev.channel, ev.data))
    log.close()
    return events


def _tum_ns(path: Path) -> list[tuple[int, list[float]]]:
    rows = []
    for line in path.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        t, *values = line.split()
        s, ns = t.split(".")
        rows.append((int(s) * 1_000_000_000 + int(ns.ljust(9, "0")), [float(v) for v in values]))
    return rows


def _pose_event(t_ns: int, values: list[float], state: int, skipped: int) -> bytes:
    m = odometry_pose_t()
    m.sensor_time_ns = t_ns
    m.position = values[:3]
    qx, qy, qz, qw = values[3:]
    m.orientation = [qw, qx, qy, qz]
    m.state, m.skipped_scans = state, skipped
    return m.encode()


def write_session(folder: Path, events: list, poses: list[tuple[int, list[float]]], states: list[int],
                  skipped: list[int], fmt) -> Path:
    """The log's events with each pose on ODOMETRY after the first lidar packet later than its scan's end."""
    folder.mkdir(parents=True)
    log = lcm.EventLog(str(folder / "capture-0000.lcm"), "w", overwrite=True)
    k = 0
    for ts, channel, data in events:
        log.write_event(ts, channel, data)
        if channel != "OUSTER_LIDAR":
            continue
        stamp = struct.unpack_from("<Q", bytes(raw_packet_t.decode(data).data), fmt.packet_header)[0]
        while k < len(poses) and poses[k][0] < stamp:
            log.write_event(ts, "ODOMETRY", _pose_event(poses[k][0], poses[k][1], states[k], skipped[k]))
            k += 1
    for t, values in poses[k:]:  # the scans whose end no later packet passed: published as the log closes
        log.write_event(events[-1][0], "ODOMETRY", _pose_event(t, values, states[k], skipped[k]))
        k += 1
    log.close()
    return folder


@pytest.fixture(scope="module")
def source(sim_gym20, tmp_path_factory) -> dict:
    """The cut log (no ODOMETRY, as the simulator writes it) and hisc-odom's trajectory of it."""
    import subprocess

    root = tmp_path_factory.mktemp("device_front_end")
    events = _events(sim_gym20 / "capture.lcm", SECONDS)
    plain = root / "plain"
    plain.mkdir()
    log = lcm.EventLog(str(plain / "capture.lcm"), "w", overwrite=True)
    for ev in events:
        log.write_event(*ev)
    log.close()
    tum = root / "hisc_odom.tum"
    subprocess.run([str(odometry_executable()), "--log", str(plain / "capture.lcm"), "-o", str(tum)], check=True,
                   stdout=subprocess.DEVNULL)
    fmt = make_packet_format(lcm_metadata(plain / "capture.lcm"))
    return {"root": root, "events": events, "poses": _tum_ns(tum), "fmt": fmt, "plain": plain}


def _map(capture: Path, out: Path, *extra: str) -> dict:
    assert main(["map", str(capture), "-o", str(out), "--no-mesh", "--no-progress", *extra]) == 0
    return json.loads((out / "timing.json").read_text())


@pytest.fixture(scope="module")
def rerun(source) -> Path:
    """hisc-odom's map of the cut log: the reference."""
    out = source["root"] / "rerun_map"
    timing = _map(source["plain"], out, "--workers", "1")
    assert timing["front_end"].startswith("hisc-odom (run here: the log holds no live odometry")
    return out


def test_the_live_odometry_is_the_front_end_of_a_device_session(source, rerun, capsys):
    poses = source["poses"]
    session = write_session(source["root"] / "whole", source["events"], poses, [TRACKING] * len(poses),
                            [0] * len(poses), source["fmt"])
    out = source["root"] / "whole_map"
    timing = _map(session, out, "--workers", "1")
    assert timing["front_end"].startswith("device odometry: the ODOMETRY channel")
    assert "front end: device odometry" in capsys.readouterr().out
    assert [t for t, _ in _tum_ns(out / "traj_odom.txt")] == [t for t, _ in poses]  # to the nanosecond
    a, b = np.load(out / "keyframes.npz"), np.load(rerun / "keyframes.npz")
    assert np.array_equal(a["times"], b["times"]) and np.allclose(a["levels"], b["levels"], atol=1e-6)
    forced = source["root"] / "forced_map"
    assert _map(session, forced, "--workers", "1", "--rerun-odometry")["front_end"] == \
        "hisc-odom (run here: --rerun-odometry)"


def test_skipped_scans_give_nearly_the_same_keyframes(source, rerun):
    """The live thread behind: every third scan skipped. Keyframes fall only on poses right after a logged one
    (deskew_ready), so some come a scan or two later, and the ones chained after them too (up to 0.45 s in the
    gym's quick turns, where a keyframe is due every 0.3 s); where both chose the same scan, its cloud is the
    same to a millimetre."""
    poses = source["poses"]
    keep = [i for i in range(len(poses)) if i % 3 != 1]
    session = write_session(source["root"] / "skipping", source["events"], [poses[i] for i in keep],
                            [TRACKING] * len(keep), [int(i % 3 == 2) for i in keep], source["fmt"])
    out = source["root"] / "skipping_map"
    timing = _map(session, out, "--workers", "1")
    assert timing["front_end"].startswith("device odometry")
    assert f"{sum(i % 3 == 2 for i in keep[1:])} scans skipped, longest gap 0.10 s" in timing["front_end"]
    a, b = np.load(out / "keyframes.npz"), np.load(rerun / "keyframes.npz")
    assert abs(len(a["times"]) - len(b["times"])) <= 1
    live = read_tum(out / "traj_odom.txt").times
    for t in a["times"][1:]:
        assert t - live[int(np.searchsorted(live, t)) - 1] < 0.075  # the scan before it is in the trajectory
    for t in b["times"]:
        assert np.abs(a["times"] - t).min() <= 0.5
    shared = np.intersect1d(a["times"], b["times"])
    assert len(shared) >= 3
    ca, cb = np.load(out / "keyframe_clouds.npz"), np.load(rerun / "keyframe_clouds.npz")

    def cloud(keys, clouds, t):
        k = int(np.flatnonzero(keys["times"] == t)[0])
        start = int(clouds["sizes"][:k].sum())
        return clouds["points"][start:start + clouds["sizes"][k]]

    for t in shared:  # the levelling (gravity seen through the trajectory) moves by a fraction of a millimetre
        near, _ = cKDTree(cloud(b, cb, t)).query(cloud(a, ca, t))
        assert np.median(near) < 1e-3 and np.mean(near < 0.01) > 0.99


def test_a_live_odometry_lost_part_of_the_way_falls_back_to_hisc_odom(source, rerun):
    poses = source["poses"]
    states = [TRACKING if i < 0.6 * len(poses) else LOST for i in range(len(poses))]
    session = write_session(source["root"] / "lost", source["events"], poses, states, [0] * len(poses),
                            source["fmt"])
    out = source["root"] / "lost_map"
    timing = _map(session, out, "--workers", "1")
    assert re.match(r"hisc-odom \(run here: the live odometry was lost 7\.\d\d s into the capture\)$",
                    timing["front_end"])
    assert np.array_equal(np.load(out / "keyframes.npz")["times"], np.load(rerun / "keyframes.npz")["times"])


def _logged(times_s, states, first=0.0, last=None) -> LoggedOdometry:
    t = (np.asarray(times_s) * 1e9).astype(np.int64)
    n = len(t)
    return LoggedOdometry(t, np.arange(n), np.tile(np.eye(4), (n, 1, 1)), np.asarray(states, np.int8),
                          np.zeros(n, np.int32), int(first * 1e9), int((times_s[-1] if last is None else last) * 1e9))


def test_usable_means_covering_unbroken_and_without_long_gaps():
    t = np.arange(1, 201) * 0.05
    ok = check_usable(_logged(t, [0] + [1] * 199))
    assert ok.trajectory is not None and len(ok.trajectory) == 199  # the initialising pose left out
    assert check_usable(_logged(t, [1] * 100 + [2] * 100)).trajectory is not None  # degraded is fine
    assert "started again" in check_usable(_logged(t, [1] * 150 + [0] * 50)).note
    assert "lost 5.00 s" in check_usable(_logged(t, [1] * 99 + [3] + [1] * 100)).note
    gap = np.r_[t[:100], t[111:]]  # 0.6 s skipped
    assert "skipped 0.60 s" in check_usable(_logged(gap, [1] * len(gap))).note
    short = np.r_[t[:100], t[109:]]  # 0.5 s
    assert check_usable(_logged(short, [1] * len(short))).trajectory is not None
    assert "ends 1.00 s before the last scan" in check_usable(_logged(t, [1] * 200, last=11.0)).note
    assert "starts 1.05 s after" in check_usable(_logged(t[20:], [1] * 180)).note
    assert "no live odometry" in check_usable(None).note


def test_two_workers_give_the_serial_keyframes_and_loops(sim_gym20, tmp_path):
    """The whole 20 s gym, loops looked for 4 s apart (the walk returns to its start): the same keyframes to the
    bit, the same loops (Open3D's ICP sums over its threads in no fixed order: the same to 1e-9)."""
    odom = tmp_path / "odom.tum"
    runs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        extra = ["--odom", str(odom)] if odom.is_file() else []  # the second run's front end: the first's poses
        timing = _map(sim_gym20, out, "--workers", workers, "--loop-gap", "4", "--sc-threshold", "0.3",
                      "--odom-drift", "0.5", "0.02", *extra)
        assert timing["workers"] == int(workers)
        if not odom.is_file():
            odom.write_bytes((out / "traj_odom.txt").read_bytes())
        runs[workers] = out
    a, b = (np.load(runs[w] / "keyframes.npz") for w in ("1", "2"))
    for key in ("times", "frame_ids", "levels", "descriptors", "levelling"):
        assert np.array_equal(a[key], b[key]), key
    ca, cb = (np.load(runs[w] / "keyframe_clouds.npz") for w in ("1", "2"))
    for key in ("sizes", "points", "views"):
        assert np.array_equal(ca[key], cb[key]), key
    candidates = loop_candidates(a["descriptors"], a["times"], ScanContextParams(threshold=0.3, exclude_recent_s=4),
                                 a["levels"][:, :3, 3])
    assert len(candidates) >= 4  # enough for the pool (fewer are checked one by one)
    la, lb = (json.loads((runs[w] / "loops.json").read_text()) for w in ("1", "2"))
    assert len(la) >= 2 and len(la) == len(lb)
    for x, y in zip(la, lb):
        assert (x["query"], x["match"], x["accepted"]) == (y["query"], y["match"], y["accepted"])
        assert x["fitness"] == pytest.approx(y["fitness"], abs=1e-9)
        assert np.allclose(x["match_T_query"], y["match_T_query"], atol=1e-9)
    assert np.allclose(a["optimised_levels"], b["optimised_levels"], atol=1e-6)
