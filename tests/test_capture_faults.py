"""hisc-capture under faults, each test asserting what was kept: kill -9 while recording, a full disk, garbage and
truncated datagrams on every port, the Ouster stream absent and vanishing, a PN Studio stream that stops and
resumes, the pairing token and the control socket, and the sensor's HTTP API failing or never answering."""

from __future__ import annotations

import json
import os
import random
import shutil
import subprocess
import time
from collections import Counter

import pytest
from capture_harness import (
    TOKEN,
    CaptureDaemon,
    ReplayProcess,
    SimCapture,
    bvh_datagrams,
    bvh_streams,
    digest,
    make_sim_capture,
    pcap_streams,
    read_session,
    replay,
    rig_performers,
    send_udp,
    wait_until,
)
from ouster_http_emulator import OusterEmulator

from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.io.pcap import PcapReader
from hisc4d.msgs import raw_packet_t
from hisc4d.paths import COMMON_DIR


@pytest.fixture(scope="session")
def sim() -> SimCapture:
    return make_sim_capture()


@pytest.fixture(scope="session")
def real_packets(sim) -> dict[str, list[bytes]]:
    """The first lidar and IMU datagrams of the simulated capture, and PN Studio frames of both performers."""
    out = {"lidar": [], "imu": []}
    with PcapReader(sim.pcap) as reader:
        for d in reader:
            key = "lidar" if d.dst_port == 7502 else "imu" if d.dst_port == 7503 else None
            if key and len(out[key]) < 64:
                out[key].append(d.payload)
            if len(out["lidar"]) >= 64 and len(out["imu"]) >= 8:
                break
    if not out["imu"]:  # the simulator's pcap holds the lidar only; its log has the IMU too
        with LcmLogReader(sim.log) as log:
            for e in log:
                if e.channel == "OUSTER_IMU":
                    out["imu"].append(bytes(raw_packet_t.decode(e.data).data))
                    if len(out["imu"]) >= 8:
                        break
    index = rig_performers()
    for name in ("wearer", "second"):
        out[name] = bvh_datagrams(sim.bvh(name), name, index[name])[:64]
    return out


def streams_of(daemon: CaptureDaemon) -> dict[str, dict]:
    return {s["name"]: s for s in daemon.status()["streams"]}


def bvh_args(sim, *names):
    return [a for n in names for a in ("--bvh", f"{n}={sim.bvh(n)}")]


# --- kill -9 -------------------------------------------------------------------------------------------------

def test_kill_9_keeps_everything_up_to_a_second_before(tmp_path, sim):
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    sender = ReplayProcess(daemon, "--pcap", str(sim.pcap), *bvh_args(sim, "wearer", "second"), "--speed", "1")
    try:
        wait_until(lambda: streams_of(daemon)["ouster_lidar"]["count"] > 3000, 30, "3000 lidar datagrams")
        time.sleep(1.0)
        kill_mono_ns = time.monotonic_ns()
        daemon.kill9()
    finally:
        sender.stop()
    [session] = daemon.sessions()
    logged = read_session(session)
    # What was sent before the kill, in sending order, is a prefix of each stream; nothing else is there.
    sources = {**pcap_streams(sim.pcap), **bvh_streams(sim)}
    for name, digests in logged.streams.items():
        assert digests == sources[name][:len(digests)], f"{name}: the log is not what was sent, in order"
    # Data reaches the disk at least once a second: each stream's last logged datagram arrived at most a second
    # (and the scheduling slack of a loaded machine) before the kill.
    lag_s = {name: (kill_mono_ns - logged.mono_ns[name][-1]) / 1e9 for name in ("ouster_lidar", "mocap/wearer",
                                                                              "mocap/second")}
    assert all(lag < 1.3 for lag in lag_s.values()), f"seconds from each stream's last logged datagram to the kill: {lag_s}"
    damaged = [f for f in logged.files if f.damage]
    assert len(damaged) <= 1 and (not damaged or damaged[0] is logged.files[-1])
    manifest = logged.manifest
    assert manifest["session"] == session.name and manifest["files"]

    sizes = {p: p.stat().st_size for p in session.glob("*.lcm")}
    daemon.start()
    try:
        wait_until(lambda: len(daemon.sessions()) == 2, 10, "a new session after the restart")
        replay(daemon, *bvh_args(sim, "wearer"), "--speed", "20")
    finally:
        assert daemon.stop() == 0, daemon.stderr
    assert {p: p.stat().st_size for p in session.glob("*.lcm")} == sizes, "the old session was written to again"
    new = read_session(daemon.sessions()[1])
    assert new.files[0].channels[0] == "OUSTER_METADATA"
    assert len(new.streams["mocap/wearer"]) == len(sources["mocap/wearer"])


# --- a full disk ---------------------------------------------------------------------------------------------

@pytest.fixture
def small_disk(tmp_path):
    """A 20 MB tmpfs, mounted as root or through sudo; unmounted afterwards."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = ["mount"] if os.geteuid() == 0 else (["sudo", "-n", "mount"] if shutil.which("sudo") else None)
    if mount is None:
        pytest.skip("a tmpfs needs root or sudo, and there is neither")
    run = subprocess.run([*mount, "-t", "tmpfs", "-o", "size=20m", "tmpfs", str(disk)], capture_output=True, text=True)
    if run.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {run.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run([*mount[:-1], "umount", "-l", str(disk)], check=True)


def record_until_disk_stops(tmp_path, sim, disk, min_free_bytes: int, speed: str):
    daemon = CaptureDaemon(tmp_path / "run", metadata=sim.metadata, output=disk / "captures",
                           extra=("--min-free-bytes", str(min_free_bytes))).start()
    sender = ReplayProcess(daemon, "--pcap", str(sim.pcap), *bvh_args(sim, "wearer"), "--speed", speed)
    try:
        wait_until(lambda: not daemon.status()["recording"], 60, "the daemon to stop recording on the full disk")
        status = daemon.status()
        assert daemon.alive()
    finally:
        sender.stop()
        assert daemon.stop() == 0, daemon.stderr
    [session] = daemon.sessions()
    return status, read_session(session)


def assert_stopped_cleanly(status, logged):
    """Every way the stop was not clean, in one failure."""
    problems = []
    if "disk full" not in status["message"] or status["stop_reason"] != "disk_full":
        problems.append(f"status says {status['stop_reason']!r}: {status['message']!r}")
    problems += [f.damage for f in logged.files if f.damage]
    if logged.files[0].channels[0] != "OUSTER_METADATA":
        problems.append("the log does not start with the metadata")
    if len(logged.streams["ouster_lidar"]) <= 100:
        problems.append(f"only {len(logged.streams['ouster_lidar'])} lidar datagrams kept")
    manifest = logged.manifest
    if manifest["stop_reason"] != "disk_full" or "disk full" not in (manifest["message"] or ""):
        problems.append(f"manifest says {manifest['stop_reason']!r}: {manifest['message']!r}")
    for name in ("ouster_lidar", "mocap/wearer"):
        if manifest["streams"][name]["count"] != len(logged.streams[name]):
            problems.append(f"manifest counts {manifest['streams'][name]['count']} {name}, the log holds "
                            f"{len(logged.streams[name])}")
    assert not problems, problems


def test_below_the_free_space_limit_recording_stops_cleanly_and_says_why(tmp_path, sim, small_disk):
    # 3.2 MB/s of lidar: the daemon's once-a-second free space check sees the disk fall below 10 MB free.
    status, logged = record_until_disk_stops(tmp_path, sim, small_disk, 10_000_000, "0.1")
    assert_stopped_cleanly(status, logged)
    assert "below min_free_bytes" in status["message"]


def test_a_disk_that_fills_between_checks_stops_cleanly(tmp_path, sim, small_disk):
    # 32 MB/s fills the 20 MB disk before the free space check: the write itself fails (ENOSPC).
    status, logged = record_until_disk_stops(tmp_path, sim, small_disk, 1_000_000, "1")
    assert_stopped_cleanly(status, logged)


# --- garbage and truncated datagrams -------------------------------------------------------------------------

def garbage(rng: random.Random, good: bytes) -> list[bytes]:
    """Empty, one byte, random of many sizes, the good datagram cut short and with its first bytes scrambled."""
    out = [b"", b"\x00", bytes(rng.randrange(256) for _ in range(7)), os.urandom(64), os.urandom(1500),
           os.urandom(30000), good[: len(good) // 2], good[:-1], good[:16], bytes(8) + good[8:],
           good + b"\x00" * 17]
    return out


def test_garbage_and_truncated_datagrams_are_logged_and_counted_never_fatal(tmp_path, sim, real_packets):
    rng = random.Random(5)
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    sent: dict[str, list[bytes]] = {"lidar": [], "imu": [], "mocap": []}
    try:
        for key, port in (("lidar", daemon.lidar_port), ("imu", daemon.imu_port), ("mocap", daemon.pnstudio_port)):
            goods = real_packets[key] if key != "mocap" else real_packets["wearer"]
            for k, good in enumerate(goods[:8]):
                batch = [good, *garbage(rng, good)] if k % 2 else [good]
                send_udp(port, batch, pause_s=0.002)
                sent[key] += batch
        # PN Studio text form that does not parse and a split frame whose continuation never comes
        pn_bad = [b"0 wearer 1.0 2.0", b"not a frame ||", real_packets["second"][0][:1472 // 2]]
        send_udp(daemon.pnstudio_port, pn_bad + [real_packets["second"][1]], pause_s=0.002)
        sent["mocap"] += pn_bad + [real_packets["second"][1]]
        wait_until(lambda: sum(s["count"] for n, s in streams_of(daemon).items() if n.startswith("mocap"))
                   >= len(sent["mocap"]), 10, "every PN Studio datagram counted")
        status = streams_of(daemon)
        assert daemon.alive()
    finally:
        assert daemon.stop() == 0, daemon.stderr
    logged = read_session(daemon.sessions()[0])
    mocap_logged = Counter(d for n, v in logged.streams.items() if n.startswith("mocap") for d in v)
    assert Counter(map(digest, sent["lidar"])) == Counter(logged.streams["ouster_lidar"])
    assert Counter(map(digest, sent["imu"])) == Counter(logged.streams["ouster_imu"])
    assert Counter(map(digest, sent["mocap"])) == mocap_logged
    bad_lidar = len(sent["lidar"]) - 8
    assert status["ouster_lidar"]["rejected"] >= bad_lidar - 1  # one of them (good + zeros) may pass the checks
    assert status["ouster_imu"]["rejected"] >= 1
    assert status["mocap/other"]["rejected"] >= 1
    good_frames = {digest(d) for d in real_packets["wearer"][:8]}
    assert good_frames <= set(logged.streams["mocap/wearer"])


# --- streams that are absent, vanish and come back ------------------------------------------------------------

def test_ouster_absent_then_vanishing_while_mocap_keeps_logging(tmp_path, sim):
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    mocap = ReplayProcess(daemon, *bvh_args(sim, "wearer", "second"), "--speed", "1", "--loop")
    try:
        wait_until(lambda: streams_of(daemon)["mocap/wearer"]["alive"], 10, "the wearer's stream alive")
        s = streams_of(daemon)
        assert not s["ouster_lidar"]["alive"] and s["ouster_lidar"]["count"] == 0

        lidar = ReplayProcess(daemon, "--pcap", str(sim.pcap), "--speed", "1")
        wait_until(lambda: streams_of(daemon)["ouster_lidar"]["alive"], 10, "the lidar alive once it sends")
        first = lidar.stop()
        wait_until(lambda: not streams_of(daemon)["ouster_lidar"]["alive"], 10, "the lidar reported dead")
        s = streams_of(daemon)
        assert s["mocap/wearer"]["alive"] and s["mocap/second"]["alive"]
        counted = s["mocap/wearer"]["count"]
        wait_until(lambda: streams_of(daemon)["mocap/wearer"]["count"] > counted + 50, 10, "mocap still counting")

        lidar = ReplayProcess(daemon, "--pcap", str(sim.pcap), "--speed", "1")
        wait_until(lambda: streams_of(daemon)["ouster_lidar"]["alive"], 10, "the lidar alive again")
        second = lidar.stop()
        sent_mocap = mocap.stop()
    finally:
        mocap.proc.poll() is None and mocap.stop()
        assert daemon.stop() == 0, daemon.stderr
    logged = read_session(daemon.sessions()[0])
    assert len(logged.streams["ouster_lidar"]) == first["sent"]["lidar"] + second["sent"]["lidar"]
    logged_mocap = len(logged.streams["mocap/wearer"]) + len(logged.streams["mocap/second"])
    assert logged_mocap == sent_mocap["sent"]["mocap"]


def test_pn_studio_performer_that_stops_and_resumes(tmp_path, sim):
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata).start()
    wearer = ReplayProcess(daemon, *bvh_args(sim, "wearer"), "--speed", "1", "--loop")
    try:
        second = ReplayProcess(daemon, *bvh_args(sim, "second"), "--speed", "1")
        wait_until(lambda: streams_of(daemon)["mocap/second"]["alive"], 10, "the second performer alive")
        first = second.stop()
        wait_until(lambda: not streams_of(daemon)["mocap/second"]["alive"], 10, "the second performer reported dead")
        assert streams_of(daemon)["mocap/wearer"]["alive"]
        second = ReplayProcess(daemon, *bvh_args(sim, "second"), "--speed", "1")
        wait_until(lambda: streams_of(daemon)["mocap/second"]["alive"], 10, "the second performer alive again")
        time.sleep(0.5)
        again = second.stop()
        sent_wearer = wearer.stop()
    finally:
        wearer.proc.poll() is None and wearer.stop()
        assert daemon.stop() == 0, daemon.stderr
    logged = read_session(daemon.sessions()[0])
    assert len(logged.streams["mocap/second"]) == first["sent"]["mocap"] + again["sent"]["mocap"]
    assert len(logged.streams["mocap/wearer"]) == sent_wearer["sent"]["mocap"]
    frames = [f for i, n, f in logged.mocap_fields if n == "second"]
    assert frames == list(range(first["sent"]["mocap"])) + list(range(again["sent"]["mocap"]))


# --- the controls --------------------------------------------------------------------------------------------

def test_pairing_token_and_control_socket(tmp_path, sim):
    daemon = CaptureDaemon(tmp_path, metadata=sim.metadata, record=False).start()
    try:
        for token in ("wrong", None, ""):
            code, body = daemon.http("POST", "/api/start", token)
            assert code == 403 and "error" in body
        code, _ = daemon.http("POST", "/api/stop", "wrong")
        assert code == 403
        assert not daemon.status()["recording"] and daemon.sessions() == []

        code, body = daemon.http("POST", "/api/start", TOKEN)
        assert code == 200 and body["recording"]
        assert len(daemon.sessions()) == 1
        code, body = daemon.http("POST", "/api/start", "wrong")
        assert code == 403 and daemon.status()["recording"]
        code, body = daemon.http("POST", "/api/stop", TOKEN)
        assert code == 200 and not body["recording"]

        run = daemon.control("status")
        assert run.returncode == 0, run.stderr
        assert json.loads(run.stdout)["recording"] is False
        run = daemon.control("start")
        assert run.returncode == 0, run.stderr
        assert daemon.status()["recording"]
        wait_until(lambda: len(daemon.sessions()) == 2, 5, "a second session")
        run = daemon.control("status")
        assert json.loads(run.stdout)["recording"] is True
        run = daemon.control("stop")
        assert run.returncode == 0 and not daemon.status()["recording"]
    finally:
        assert daemon.stop() == 0, daemon.stderr
    for session in daemon.sessions():
        assert json.loads((session / "manifest.json").read_text())["stop_reason"]
    run = subprocess.run([str(daemon.args[0]), "status", "--control-socket", str(tmp_path / "nobody.sock")],
                         capture_output=True, text=True, timeout=10)
    assert run.returncode != 0 and "nobody.sock" in run.stderr


# --- the sensor's HTTP API -----------------------------------------------------------------------------------

METADATA = COMMON_DIR / "config" / "ouster_os1_128.json"


def test_sensor_configured_and_metadata_fetched_over_http(tmp_path):
    with OusterEmulator(METADATA) as sensor:
        sensor.fail_first = 2
        daemon = CaptureDaemon(tmp_path, metadata=None, ouster_http=sensor.url).start()
        try:
            wait_until(lambda: daemon.status().get("metadata"), 20, "the metadata fetched from the emulator")
        finally:
            assert daemon.stop() == 0, daemon.stderr
        assert [r.answered for r in sensor.requests[:2]] == [503, 503]
        assert len(sensor.configs) == 1
        config = sensor.configs[0]
        assert config["lidar_mode"] == "1024x20"
        assert config["udp_port_lidar"] == daemon.lidar_port and config["udp_port_imu"] == daemon.imu_port
        assert config["udp_dest"] == "127.0.0.1"
        assert "GET" in {r.method for r in sensor.requests if r.path.startswith("/api/v1/sensor/metadata")}
        fetched = json.loads(sensor.metadata_text())
    logged = read_session(daemon.sessions()[0])
    assert logged.files[0].channels[0] == "OUSTER_METADATA"
    assert json.loads(logged.metadata_json[0]) == fetched
    assert logged.manifest["sensor_metadata"] == fetched
    assert fetched["lidar_data_format"]["columns_per_frame"] == 1024


def test_sensor_that_never_answers_is_one_clear_error(tmp_path, sim):
    with OusterEmulator(METADATA) as sensor:
        sensor.hang_all = True
        sensor.hang_s = 5.0
        daemon = CaptureDaemon(tmp_path, metadata=None, ouster_http=sensor.url, record=False)
        started = time.monotonic()
        daemon.start()
        try:
            problem = wait_until(lambda: sensor_problem(daemon), 60, "the daemon to report the silent sensor")
            elapsed = time.monotonic() - started
            # The other streams are not held up by the sensor's silence.
            replay(daemon, *bvh_args(sim, "wearer"), "--speed", "20")
            assert streams_of(daemon)["mocap/wearer"]["count"] > 0
            assert daemon.alive()
        finally:
            assert daemon.stop() == 0, daemon.stderr
        assert sensor.requests, "the daemon never asked"
    assert sensor.url in problem and "no answer" in problem, problem
    # Each of 1 + http_retries tries waits at most http_timeout_s (0.5 s) plus the pause between tries.
    assert elapsed < 4 * (0.5 + 0.5) + 10
    lines = [ln for ln in daemon.stderr.splitlines() if sensor.url in ln]
    assert lines and all(ln.startswith("hisc-capture: ouster: ") for ln in lines), lines


def sensor_problem(daemon: CaptureDaemon) -> str | None:
    """The part of the daemon's status message about the sensor."""
    parts = [p for p in daemon.status()["message"].split("; ") if p.startswith("ouster:")]
    return parts[0] if parts else None
