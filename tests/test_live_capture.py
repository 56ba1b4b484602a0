"""hisc-capture's live parts on a replayed simulated capture: the odometry thread publishes and logs an ODOMETRY
pose stream, the live sync detectors log the start jump (SYNC) on the LiDAR height within 50 ms of the true apex
and on the wearer's hips height within 50 ms on the suit's clock, and the status and /api/map show them."""

from __future__ import annotations

import json
import urllib.request

import lcm
import numpy as np
import pytest
from capture_harness import CaptureDaemon, make_sim_capture, replay, wait_until

from hiscmsg import odometry_pose_t, sync_event_t

TOLERANCE_S = 0.05


@pytest.fixture(scope="module")
def sim():
    return make_sim_capture()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, sim):
    """The simulated capture's own log replayed once at its recorded rate into a recording daemon."""
    d = CaptureDaemon(tmp_path_factory.mktemp("live"), metadata=sim.metadata, record=True)
    d.start()
    try:
        replay(d, "--log", str(sim.log), "--speed", "1", timeout_s=300)
        wait_until(lambda: d.status()["odometry"] is not None, 10, "a pose in the status")
        d.assert_recording()
        status = d.status()
        with urllib.request.urlopen(f"http://127.0.0.1:{d.http_port}/api/map?since=0", timeout=5) as r:
            live_map = json.loads(r.read())
    finally:
        assert d.stop() == 0, d.stderr
    [session] = d.sessions()
    poses, events = [], []
    for path in sorted(session.glob("capture-*.lcm")):
        for e in lcm.EventLog(str(path), "r"):
            if e.channel == "ODOMETRY":
                poses.append(odometry_pose_t.decode(e.data))
            elif e.channel == "SYNC":
                events.append(sync_event_t.decode(e.data))
    return status, live_map, poses, events


def first_start(events, stream: str) -> float:
    """The apex of the first start jump: a higher hop of the same jump is reported again and replaces it; a second
    jump sooner than the detector's end_after_s (10 s; the 15 s capture's jumps are 9 s apart) repeats the start."""
    starts = [e.peak_time_ns * 1e-9 for e in events if e.stream == stream and e.kind == sync_event_t.KIND_START]
    assert starts, f"no start jump on {stream}: {[(e.stream, e.kind, e.peak_time_ns) for e in events]}"
    return [t for t in starts if t < starts[0] + 2.0][-1]


def test_odometry_poses_are_logged(recorded, sim):
    status, _, poses, _ = recorded
    assert len(poses) > 100, f"{len(poses)} poses in the log"
    tracked = [p for p in poses if p.state in (odometry_pose_t.STATE_TRACKING, odometry_pose_t.STATE_DEGRADED)]
    assert len(tracked) > 0.8 * len(poses)
    times = np.array([p.sensor_time_ns for p in poses])
    assert np.all(np.diff(times) > 0)
    assert all(p.processing_ms > 0 for p in tracked)
    gt = np.load(sim.dir / "gt.npz")
    # Sensor-clock times: within the capture.
    span = (times - int(gt["sensor_clock_start_ns"])) * 1e-9
    assert span[0] < 1.0 and span[-1] > 10.0
    odometry = status["odometry"]
    assert odometry["state"] in ("tracking", "degraded")
    assert odometry["skipped_scans"] == sum(p.skipped_scans for p in poses)


def test_start_jump_on_the_lidar(recorded, sim):
    _, _, _, events = recorded
    gt = np.load(sim.dir / "gt.npz")
    apex = first_start(events, "lidar") - float(gt["sensor_clock_start_ns"]) * 1e-9
    assert abs(apex - float(gt["start_jump_apex_s"])) < TOLERANCE_S


def test_start_jump_on_the_wearer(recorded, sim):
    _, _, _, events = recorded
    gt = np.load(sim.dir / "gt.npz")
    offset_s, rate = (float(v) for v in gt["wearer_mocap_clock"])  # lidar_time = offset + mocap_time * rate
    apex = offset_s + first_start(events, "wearer") * rate
    assert abs(apex - float(gt["start_jump_apex_s"])) < TOLERANCE_S


def test_status_and_map_show_the_live_parts(recorded):
    status, live_map, _, events = recorded
    listed = {(e["stream"], e["kind"]) for e in status["sync_events"]}
    assert ("lidar", "start") in listed and ("wearer", "start") in listed
    assert len(listed) == len({(e.stream, e.kind) for e in events})
    assert live_map["cell_m"] == 0.25 and not live_map["reset"]
    assert len(live_map["cells"]) >= 2 * 50 and len(live_map["cells"]) % 2 == 0
    assert 2 <= len(live_map["trajectory"]) <= 4000 and 2 <= len(live_map["scan"]) <= 3000
    assert len(live_map["pose"]) == 3
    # The trajectory ends at the pose.
    assert live_map["trajectory"][-2:] == live_map["pose"][:2]
