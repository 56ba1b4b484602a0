"""hisc-replay on the wire: a BVH file arrives as the PN Studio datagrams the Python reader and encoder make from it
(the C++ BVH reader cross-checked against hisc4d.mocap.bvh), a pcap's lidar and IMU datagrams arrive byte for byte
on their ports, and bad input gives one clear line."""

from __future__ import annotations

import json
import socket
import subprocess
import threading

import pytest
from capture_harness import (
    SimCapture,
    binary,
    bvh_datagrams,
    digest,
    log_source_streams,
    make_sim_capture,
    pcap_streams,
)

from hisc4d.errors import HiscError
from hisc4d.mocap.bvh import read_bvh


@pytest.fixture(scope="session")
def sim() -> SimCapture:
    return make_sim_capture()


SO_RCVBUFFORCE = 33  # Linux, not exported by Python's socket module


class Listener:
    """A UDP socket on 127.0.0.1 collecting every datagram in a thread."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:  # as root past net.core.rmem_max: a loaded test machine must not drop what the replay sent
            self.sock.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, 256 << 20)
        except PermissionError:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 256 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.got: list[bytes] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                self.got.append(self.sock.recv(70000))
            except TimeoutError:
                continue

    def close(self) -> list[bytes]:
        self._stop.set()
        self._thread.join()
        self.sock.close()
        return self.got


def run_replay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(binary("hisc-replay")), "--quiet", *args], capture_output=True, text=True, timeout=120)


def test_bvh_frames_are_what_python_reads_and_encodes(sim, common_dir):
    mocap = Listener()
    run = run_replay("--bvh", f"second={sim.bvh('second')}", "--rig", str(common_dir / "config" / "rig.json"),
                     "--pnstudio-port", str(mocap.port), "--speed", "10")
    got = mocap.close()
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    expected = bvh_datagrams(sim.bvh("second"), "second", 1)
    assert summary["sent"] == {"lidar": 0, "imu": 0, "mocap": len(expected)}
    assert len(got) == len(expected)
    mismatched = [k for k, (a, b) in enumerate(zip(got, expected)) if a != b]
    assert not mismatched, f"{len(mismatched)} frames differ, the first is frame {mismatched[0]}"


def test_pcap_datagrams_arrive_on_their_ports_in_order(sim):
    lidar, imu = Listener(), Listener()
    run = run_replay("--pcap", str(sim.pcap), "--lidar-port", str(lidar.port), "--imu-port", str(imu.port),
                     "--speed", "1", "--duration", "3")
    got_lidar, got_imu = lidar.close(), imu.close()
    assert run.returncode == 0, run.stderr
    source = pcap_streams(sim.pcap)
    summary = json.loads(run.stdout)
    assert 3000 < summary["sent"]["lidar"] < len(source["ouster_lidar"])
    assert summary["sent"]["imu"] == len(got_imu)
    assert [digest(d) for d in got_lidar] == source["ouster_lidar"][:summary["sent"]["lidar"]]
    assert [digest(d) for d in got_imu] == source.get("ouster_imu", [])[:len(got_imu)]


def test_log_streams_filtered_and_looped(sim):
    imu, mocap = Listener(), Listener()
    run = run_replay("--log", str(sim.log), "--streams", "imu", "--imu-port", str(imu.port), "--pnstudio-port",
                     str(mocap.port), "--lidar-port", str(mocap.port), "--speed", "0", "--loop", "--duration", "5")
    got_imu, got_other = imu.close(), mocap.close()
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    source = log_source_streams(sim.log)["ouster_imu"]
    assert summary["sent"]["lidar"] == summary["sent"]["mocap"] == 0 and not got_other
    assert summary["loops"] >= 1
    assert [digest(d) for d in got_imu] == (source * (summary["loops"] + 1))[:len(got_imu)]


@pytest.mark.parametrize("damage, cpp_error", [
    (lambda t: t.replace("Frame Time: 0.01", "Frame Time: -1"), "'Frame Time:' needs one positive number"),
    (lambda t: t.replace("MOTION", "M0TION"), "no MOTION section"),
    (lambda t: t.rsplit("\n", 2)[0] + "\n", "frame lines"),
    (lambda t: t.replace("Yrotation", "Wrotation", 1), "unknown channel 'Wrotation'"),
])
def test_malformed_bvh_is_one_line_like_python(sim, tmp_path, damage, cpp_error):
    bad = tmp_path / "bad.bvh"
    bad.write_text(damage(sim.bvh("wearer").read_text()))
    run = run_replay("--bvh", f"wearer={bad}", "--speed", "0", "--pnstudio-port", "9")
    assert run.returncode == 1
    line = run.stderr.strip()
    assert "\n" not in line and line.startswith(f"{bad}: line ") and cpp_error in line
    with pytest.raises(HiscError) as py:
        read_bvh(bad)
    assert line.split(":")[1] == str(py.value).split(":")[1], f"C++ and Python name different lines: {line} / {py.value}"


@pytest.mark.parametrize("args, message", [
    (["--speed", "1"], "give --pcap and/or --bvh, or --log"),
    (["--bvh", "wearer"], "is not NAME=FILE"),
    (["--pcap", "/nonexistent.pcap"], "File does not exist"),
    (["--speed", "-2", "--bvh", "a=b"], "--speed"),
])
def test_bad_arguments_are_refused(args, message):
    run = run_replay(*args)
    assert run.returncode != 0
    assert message in run.stderr


def test_help_names_every_option():
    run = run_replay("--help")
    assert run.returncode == 0
    for option in ("--pcap", "--bvh", "--log", "--speed", "--loop", "--lidar-port", "--imu-port", "--pnstudio-port",
                   "--duration", "--rig"):
        assert option in run.stdout
