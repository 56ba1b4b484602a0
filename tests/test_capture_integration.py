"""The simulated capture replayed by hisc-replay is logged by hisc-capture: the desktop reads the log and finds every
datagram byte for byte, with monotonic receive times and the metadata at the start of every file, the manifest
agrees, and the same log plays in lcm-logplayer."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from collections import Counter

import pytest
from capture_harness import (
    CaptureDaemon,
    SimCapture,
    bvh_streams,
    digest,
    log_source_streams,
    make_sim_capture,
    pcap_streams,
    read_session,
    replay,
)

from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.msgs import mocap_datagram_t, raw_packet_t, sensor_metadata_t


@pytest.fixture(scope="session")
def sim() -> SimCapture:
    return make_sim_capture()


def wait_for_counts(daemon: CaptureDaemon, expected: dict[str, int], settle_s: float = 3.0) -> None:
    """Until the daemon has received what was sent, or its counts stop moving (then the comparison says what is
    missing)."""
    last, since = None, time.monotonic()
    while time.monotonic() - since < settle_s:
        counts = {s["name"]: s["count"] for s in daemon.status()["streams"]}
        if all(counts.get(name, 0) >= n for name, n in expected.items()):
            return
        if counts != last:
            last, since = counts, time.monotonic()
        time.sleep(0.1)


def record(tmp_path, sim: SimCapture, *replay_args: str, expected: dict[str, list[bytes]]):
    """One session: the daemon records while hisc-replay sends, then stops cleanly; the session as the desktop
    reads it."""
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    try:
        sent = replay(daemon, *replay_args)
        wait_for_counts(daemon, {name: len(v) for name, v in expected.items()})
        daemon.assert_recording()
    finally:
        assert daemon.stop() == 0, daemon.stderr
    [session] = daemon.sessions()
    return sent, read_session(session)


def assert_same_datagrams(session, expected: dict[str, list[bytes]]):
    drops = {name: s["drops"] for name, s in session.manifest["streams"].items()}
    for name, digests in expected.items():
        got = Counter(session.streams.get(name, []))
        want = Counter(digests)
        assert got == want, (f"{name}: {sum((want - got).values())} datagrams missing, "
                             f"{sum((got - want).values())} not sent, of {len(digests)}; drops the daemon "
                             f"counted: {drops}")


def assert_well_formed(session, sim: SimCapture):
    for f in session.files:
        assert f.damage is None, f.damage
        assert f.channels and f.channels[0] == "OUSTER_METADATA", f"{f.path.name} does not start with the metadata"
    assert session.metadata_json and all(json.loads(m) == json.loads(sim.metadata.read_text())
                                         for m in session.metadata_json)
    for name, times in session.mono_ns.items():
        bad = [i for i in range(1, len(times)) if times[i] < times[i - 1]]
        assert not bad, f"{name}: host_mono_ns goes back at {len(bad)} datagrams, first at {bad[0]}"
    manifest = session.manifest
    assert manifest["stop_reason"]
    assert manifest["stop_real_ns"] >= manifest["start_real_ns"] > 0
    assert [f["name"] for f in manifest["files"]] == [f.path.name for f in session.files]
    assert sum(f["events"] for f in manifest["files"]) == sum(len(f.channels) for f in session.files)
    for name, digests in session.streams.items():
        assert manifest["streams"][name]["count"] == len(digests), name


def test_pcap_and_bvh_replay_is_logged_byte_for_byte(tmp_path, sim):
    expected = {**pcap_streams(sim.pcap), **bvh_streams(sim)}
    sent, session = record(tmp_path, sim, "--pcap", str(sim.pcap), "--bvh", f"wearer={sim.bvh('wearer')}",
                           "--bvh", f"second={sim.bvh('second')}", "--speed", "1", expected=expected)
    assert sent["sent"]["lidar"] == len(expected["ouster_lidar"])
    assert sent["sent"]["mocap"] == len(expected["mocap/wearer"]) + len(expected["mocap/second"])
    assert_same_datagrams(session, expected)
    assert_well_formed(session, sim)
    indices = {name: i for i, name, _ in session.mocap_fields}
    assert indices == {"wearer": 0, "second": 1}
    assert sorted(f for i, n, f in session.mocap_fields if n == "second") == list(range(len(expected["mocap/second"])))
    play_in_lcm_logplayer(session.files[0].path, tmp_path)


def test_log_replay_is_logged_byte_for_byte(tmp_path, sim):
    expected = log_source_streams(sim.log)
    assert set(expected) == {"ouster_lidar", "ouster_imu", "mocap/wearer", "mocap/second"}
    sent, session = record(tmp_path, sim, "--log", str(sim.log), "--speed", "1", expected=expected)
    assert sum(sent["sent"].values()) == sum(len(v) for v in expected.values())
    assert_same_datagrams(session, expected)
    assert_well_formed(session, sim)


def play_in_lcm_logplayer(log_path, tmp_path):
    """lcm-logplayer plays the whole log (100 x faster) into LCM's file provider, which logs every message it is
    given: the same channels and bytes, in order, as the desktop reads from the daemon's log. (A multicast
    subscriber in Python drops messages on a loaded machine, the file provider loses none.)"""
    player = shutil.which("lcm-logplayer")
    if player is None:
        pytest.skip("lcm-logplayer is not installed (Debian liblcm-bin)")
    played = tmp_path / "played.lcm"
    run = subprocess.run([player, "-s", "100", "-l", f"file://{played}?mode=w", str(log_path)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    with LcmLogReader(log_path) as log:
        want = [(e.channel, digest(e.data)) for e in log]
    with LcmLogReader(played) as log:
        got = [(e.channel, digest(e.data)) for e in log]
        assert log.damage is None, log.damage
    assert len(got) == len(want) and got == want
    decoders = {"OUSTER_METADATA": sensor_metadata_t, "OUSTER_IMU": raw_packet_t, "OUSTER_LIDAR": raw_packet_t,
                "MOCAP": mocap_datagram_t}
    with LcmLogReader(played) as log:
        for e in log:
            if e.channel in decoders:
                decoders[e.channel].decode(e.data)
