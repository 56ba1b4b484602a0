"""The simulated capture replayed by hisc-replay is logged by hisc-capture: the desktop reads the log and finds every
datagram byte for byte, with monotonic receive times and the metadata at the start of every file, the manifest
agrees, and the same log plays in lcm-logplayer."""

from __future__ import annotations

import json
import shutil
import subprocess
import threading
from collections import Counter

import lcm
import pytest
from capture_harness import (
    CaptureDaemon,
    SimCapture,
    bvh_streams,
    free_port,
    log_source_streams,
    make_sim_capture,
    pcap_streams,
    read_session,
    replay,
    wait_until,
)

from hisc4d.msgs import mocap_datagram_t, raw_packet_t, sensor_metadata_t


@pytest.fixture(scope="session")
def sim(tmp_path_factory) -> SimCapture:
    return make_sim_capture(tmp_path_factory.getbasetemp().parent)


def logged_everything(daemon: CaptureDaemon, expected: dict[str, int]):
    counts = {s["name"]: s["count"] for s in daemon.status()["streams"]}
    return all(counts.get(name, 0) >= n for name, n in expected.items())


def record(tmp_path, sim: SimCapture, *replay_args: str, expected: dict[str, list[bytes]]):
    """One session: the daemon records while hisc-replay sends, then stops cleanly; the session as the desktop
    reads it."""
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    try:
        sent = replay(daemon, *replay_args)
        counts = {name: len(v) for name, v in expected.items()}
        wait_until(lambda: logged_everything(daemon, counts), 20, f"the daemon to count {counts}")
    finally:
        assert daemon.stop() == 0, daemon.stderr
    [session] = daemon.sessions()
    return sent, read_session(session)


def assert_same_datagrams(logged: dict[str, list[bytes]], expected: dict[str, list[bytes]]):
    for name, digests in expected.items():
        got = Counter(logged.get(name, []))
        want = Counter(digests)
        assert got == want, (f"{name}: {sum((want - got).values())} datagrams missing, "
                             f"{sum((got - want).values())} not sent, of {len(digests)}")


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
                           "--bvh", f"second={sim.bvh('second')}", "--speed", "2", expected=expected)
    assert sent["sent"]["lidar"] == len(expected["ouster_lidar"])
    assert sent["sent"]["mocap"] == len(expected["mocap/wearer"]) + len(expected["mocap/second"])
    assert_same_datagrams(session.streams, expected)
    assert_well_formed(session, sim)
    indices = {name: i for i, name, _ in session.mocap_fields}
    assert indices == {"wearer": 0, "second": 1}
    assert sorted(f for i, n, f in session.mocap_fields if n == "second") == list(range(len(expected["mocap/second"])))
    play_in_lcm_logplayer(session.files[0].path, tmp_path)


def test_log_replay_is_logged_byte_for_byte(tmp_path, sim):
    expected = log_source_streams(sim.log)
    assert set(expected) == {"ouster_lidar", "ouster_imu", "mocap/wearer", "mocap/second"}
    sent, session = record(tmp_path, sim, "--log", str(sim.log), "--speed", "2", expected=expected)
    assert sum(sent["sent"].values()) == sum(len(v) for v in expected.values())
    assert_same_datagrams(session.streams, expected)
    assert_well_formed(session, sim)


def play_in_lcm_logplayer(log_path, tmp_path):
    """lcm-logplayer publishes the log's metadata, IMU and PN Studio messages on an LCM URL of this test alone; a
    Python subscriber gets every one of them, decoded, in order (the lidar is read through but not played: a
    loopback multicast burst of 30 MB/s would drop in the subscriber, not in the log)."""
    player = shutil.which("lcm-logplayer")
    if player is None:
        pytest.skip("lcm-logplayer is not installed (Debian liblcm-bin)")
    channels = "OUSTER_METADATA|OUSTER_IMU|MOCAP"
    from hisc4d.io.lcmlog import LcmLogReader
    with LcmLogReader(log_path) as log:
        want = [(e.channel, e.data) for e in log if e.channel in channels.split("|")]
    url = f"udpm://239.255.76.67:{free_port()}?ttl=0"
    lc = lcm.LCM(url)
    got = []
    lc.subscribe(f"({channels})", lambda channel, data: got.append((channel, data)))
    done = threading.Event()

    def handle():
        while not done.is_set():
            lc.handle_timeout(100)

    t = threading.Thread(target=handle, daemon=True)
    t.start()
    run = subprocess.run([player, "-s", "5", "-e", f"^({channels})$", "-l", url, str(log_path)],
                         capture_output=True, text=True, timeout=300)
    wait_until(lambda: len(got) >= len(want), 10, f"{len(want)} messages from lcm-logplayer (got {len(got)})")
    done.set()
    t.join()
    assert run.returncode == 0, run.stderr
    assert got == want
    decoders = {"OUSTER_METADATA": sensor_metadata_t, "OUSTER_IMU": raw_packet_t, "MOCAP": mocap_datagram_t}
    for channel, data in got:
        decoders[channel].decode(data)
