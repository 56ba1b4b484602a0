"""What the capture daemon's integration and fault tests share: a simulated capture, the daemon and hisc-replay as
real processes on 127.0.0.1, and the datagrams of a recording and of a logged session as multisets of digests.

The binaries come from $HISC_BIN_DIR, else build/bin (scripts/setup builds them there).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import subprocess
import time
import urllib.error
import urllib.request
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.io.pcap import PcapReader
from hisc4d.mocap.bvh import read_bvh
from hisc4d.mocap.pns_datagram import encode_binary
from hisc4d.msgs import mocap_datagram_t, raw_packet_t, sensor_metadata_t
from hisc4d.paths import COMMON_DIR, REPO_ROOT
from hisc4d.sim.cache import shared_test_capture

BIN_DIR = Path(os.environ.get("HISC_BIN_DIR") or REPO_ROOT / "build" / "bin")
LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
TOKEN = "test-pairing-token"
TEST_MIN_FREE_BYTES = 64 << 20  # the recording floor of the tests' daemons (rig default: 2 GB)
PERFORMERS = ("wearer", "second")


def binary(name: str) -> Path:
    path = BIN_DIR / name
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it (scripts/setup) or point HISC_BIN_DIR at a build's bin folder")
    return path


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def digest(data: bytes) -> bytes:
    return hashlib.blake2b(data, digest_size=16).digest()


def wait_until(predicate, timeout_s: float, what: str, every_s: float = 0.1):
    end = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > end:
            pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(every_s)


# --- the simulated capture -------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SimCapture:
    dir: Path

    @property
    def pcap(self) -> Path:
        return self.dir / "ouster.pcap"

    @property
    def log(self) -> Path:
        return self.dir / "capture.lcm"

    @property
    def metadata(self) -> Path:
        return self.dir / "ouster.json"

    def bvh(self, performer: str) -> Path:
        return self.dir / f"{performer}.bvh"


def make_sim_capture() -> SimCapture:
    """The simulated capture the cross-language tests share (hisc4d.sim.cache.shared_test_capture)."""
    return SimCapture(shared_test_capture())


def rig_performers() -> dict[str, int]:
    rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
    return {p["name"]: p["avatar_index"] for p in rig["performers"]}


# --- what a recording holds, by stream ------------------------------------------------------------------------

Streams = dict[str, list[bytes]]  # stream name -> digests in sending order


def pcap_streams(path: Path, lidar_port: int = 7502, imu_port: int = 7503) -> Streams:
    out: Streams = defaultdict(list)
    with PcapReader(path) as reader:
        for d in reader:
            if d.dst_port == lidar_port:
                out["ouster_lidar"].append(digest(d.payload))
            elif d.dst_port == imu_port:
                out["ouster_imu"].append(digest(d.payload))
    return out


def bvh_datagrams(path: Path, name: str, avatar_index: int) -> list[bytes]:
    """The PN Studio datagrams hisc-replay sends for a BVH file: frame k with frame index k."""
    bvh = read_bvh(path)
    motion = bvh.motion.astype(np.float32)
    return [encode_binary(motion[k], avatar_index, name, k) for k in range(bvh.frame_count)]


def bvh_streams(sim: SimCapture, performers=PERFORMERS) -> Streams:
    index = rig_performers()
    return {f"mocap/{p}": [digest(d) for d in bvh_datagrams(sim.bvh(p), p, index[p])] for p in performers}


def log_source_streams(path: Path) -> Streams:
    """The sensor datagrams of a capture log (what hisc-replay --log sends), by stream."""
    out: Streams = defaultdict(list)
    names = {v: k for k, v in rig_performers().items()}
    with LcmLogReader(path) as log:
        for e in log:
            if e.channel == "OUSTER_LIDAR":
                out["ouster_lidar"].append(digest(raw_packet_t.decode(e.data).data))
            elif e.channel == "OUSTER_IMU":
                out["ouster_imu"].append(digest(raw_packet_t.decode(e.data).data))
            elif e.channel == "MOCAP":
                m = mocap_datagram_t.decode(e.data)
                out[f"mocap/{names.get(m.avatar_index, m.avatar_name)}"].append(digest(m.data))
    return out


@dataclass
class LoggedFile:
    path: Path
    channels: list[str] = field(default_factory=list)  # every event's channel, in order
    damage: str | None = None


@dataclass
class LoggedSession:
    dir: Path
    files: list[LoggedFile]
    streams: Streams  # stream -> digests in log order
    mono_ns: dict[str, list[int]]
    metadata_json: list[str]
    mocap_fields: list[tuple[int, str, int]]  # (avatar_index, avatar_name, frame_index) of each MOCAP event

    @property
    def manifest(self) -> dict:
        return json.loads((self.dir / "manifest.json").read_text())

    def counts(self) -> dict[str, int]:
        return {k: len(v) for k, v in self.streams.items()}


def read_session(session_dir: Path) -> LoggedSession:
    """Every file of a session, in order, read by the desktop's reader; a damaged tail ends a file, counted."""
    files, streams, mono = [], defaultdict(list), defaultdict(list)
    metadata, mocap_fields = [], []
    names = {v: k for k, v in rig_performers().items()}
    for path in sorted(session_dir.glob("capture-*.lcm")):
        f = LoggedFile(path)
        with LcmLogReader(path) as log:
            for e in log:
                f.channels.append(e.channel)
                if e.channel in ("OUSTER_LIDAR", "OUSTER_IMU"):
                    m = raw_packet_t.decode(e.data)
                    name = "ouster_lidar" if e.channel == "OUSTER_LIDAR" else "ouster_imu"
                elif e.channel == "MOCAP":
                    m = mocap_datagram_t.decode(e.data)
                    name = f"mocap/{names.get(m.avatar_index, 'other')}"
                    mocap_fields.append((m.avatar_index, m.avatar_name, m.frame_index))
                elif e.channel == "OUSTER_METADATA":
                    metadata.append(sensor_metadata_t.decode(e.data).json)
                    continue
                else:
                    continue
                streams[name].append(digest(bytes(m.data)))
                mono[name].append(m.host_mono_ns)
            f.damage = log.damage
        files.append(f)
    return LoggedSession(session_dir, files, streams, mono, metadata, mocap_fields)


def sessions(output: Path) -> list[Path]:
    return sorted(p for p in output.iterdir() if p.is_dir()) if output.is_dir() else []


# --- the processes ---------------------------------------------------------------------------------------------

def write_rig(path: Path, output: Path, control_socket: Path, http_port: int, lidar_port: int, imu_port: int,
              pnstudio_port: int, metadata: Path | None, ouster_http: str | None = None,
              **capture_overrides) -> Path:
    """The default rig with a capture section for one test: its own folder, ports, socket and token."""
    rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
    capture = rig.get("capture", {})
    ouster = dict(capture.get("ouster", {}))
    ouster.update({"host": "127.0.0.1" if ouster_http else None, "metadata_file": str(metadata) if metadata else None,
                   "lidar_port": lidar_port, "imu_port": imu_port, "configure": True, "http_timeout_s": 0.5,
                   "http_retries": 3, "udp_dest": "auto"})
    # The rig's 2 GB floor is sized for 20-minute captures; a test's are tens of MB, and a CI disk may have less free.
    capture.update({"ouster": ouster, "pnstudio": {**capture.get("pnstudio", {}), "port": pnstudio_port},
                    "bind_address": "127.0.0.1", "output_dir": str(output), "lcm_url": LCM_URL,
                    "min_free_bytes": TEST_MIN_FREE_BYTES,
                    "control_socket": str(control_socket), "stream_timeout_s": 0.5,
                    "http": {**capture.get("http", {}), "bind": "127.0.0.1", "port": http_port,
                             "pairing_token": TOKEN},
                    "button": {**capture.get("button", {}), "device": None}})
    capture.update(capture_overrides)
    rig["capture"] = capture
    path.write_text(json.dumps(rig, indent=2))
    return path


class CaptureDaemon:
    """`hisc-capture run` in a folder of its own, with free ports; stdout and stderr kept in files."""

    def __init__(self, root: Path, metadata: Path | None, record: bool = True, ouster_http: str | None = None,
                 output: Path | None = None, extra: tuple[str, ...] = (), **capture_overrides):
        self.root = root
        root.mkdir(parents=True, exist_ok=True)
        self.output = output or root / "captures"
        self.lidar_port, self.imu_port, self.pnstudio_port = free_port(), free_port(), free_port()
        self.http_port = free_port(socket.SOCK_STREAM)
        self.control_socket = root / "capture.sock"
        self.rig = write_rig(root / "rig.json", self.output, self.control_socket, self.http_port, self.lidar_port,
                             self.imu_port, self.pnstudio_port, metadata, ouster_http, **capture_overrides)
        self.args = [str(binary("hisc-capture")), "run", "--rig", str(self.rig), "--output", str(self.output),
                     "--lidar-port", str(self.lidar_port), "--imu-port", str(self.imu_port),
                     "--pnstudio-port", str(self.pnstudio_port), "--http-port", str(self.http_port),
                     "--control-socket", str(self.control_socket), "--lcm-url", LCM_URL, "--button-device", "",
                     "--bind", "127.0.0.1"]
        if metadata:
            self.args += ["--metadata", str(metadata)]
        if ouster_http:
            self.args += ["--ouster-http", ouster_http]
        if record:
            self.args.append("--record")
        self.args += list(extra)
        self.proc: subprocess.Popen | None = None
        self.runs = 0

    @property
    def stdout(self) -> str:
        return (self.root / f"stdout-{self.runs}.txt").read_text(errors="replace")

    @property
    def stderr(self) -> str:
        return (self.root / f"stderr-{self.runs}.txt").read_text(errors="replace")

    def start(self, wait_ready: bool = True, timeout_s: float = 30.0) -> CaptureDaemon:
        self.runs += 1
        out = open(self.root / f"stdout-{self.runs}.txt", "wb")
        err = open(self.root / f"stderr-{self.runs}.txt", "wb")
        self.proc = subprocess.Popen(self.args, stdout=out, stderr=err)
        out.close()
        err.close()
        if wait_ready:
            def ready():
                if self.proc.poll() is not None:
                    pytest.fail(f"hisc-capture exited with {self.proc.returncode}: {self.stderr.strip()[-2000:]}")
                return "ready" in self.stdout
            wait_until(ready, timeout_s, "hisc-capture to say it is ready")
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def http(self, method: str, path: str, token: str | None = None) -> tuple[int, dict]:
        req = urllib.request.Request(f"http://127.0.0.1:{self.http_port}{path}", method=method,
                                     data=b"" if method == "POST" else None)
        if token is not None:
            req.add_header("X-Hisc-Token", token)
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status, json.loads(r.read() or b"{}")
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read() or b"{}")

    def status(self) -> dict:
        code, body = self.http("GET", "/api/status")
        assert code == 200, body
        return body

    def assert_recording(self) -> None:
        """Still recording: a recording the daemon stopped by itself (a full disk) fails here with its reason, not
        later as data missing from the log."""
        status = self.status()
        assert status["recording"], f"hisc-capture stopped recording: {status['stop_reason']}: {status['message']}"

    def stream(self, name: str) -> dict:
        found = [s for s in self.status()["streams"] if s["name"] == name]
        assert found, f"no stream {name} in the status"
        return found[0]

    def control(self, command: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(binary("hisc-capture")), command, "--control-socket", str(self.control_socket)],
                              capture_output=True, text=True, timeout=10)

    def stop(self, timeout_s: float = 30.0) -> int:
        if not self.alive():
            return self.proc.returncode if self.proc else 0
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            pytest.fail(f"hisc-capture did not stop within {timeout_s:.0f} s of SIGTERM")

    def kill9(self) -> None:
        self.proc.kill()
        self.proc.wait()

    def sessions(self) -> list[Path]:
        return sessions(self.output)

    def replay_args(self) -> list[str]:
        return ["--host", "127.0.0.1", "--lidar-port", str(self.lidar_port), "--imu-port", str(self.imu_port),
                "--pnstudio-port", str(self.pnstudio_port), "--rig", str(self.rig)]


def replay(daemon: CaptureDaemon, *args: str, timeout_s: float = 120.0) -> dict:
    """hisc-replay to the daemon's ports until it ends; its summary (what it sent)."""
    run = subprocess.run([str(binary("hisc-replay")), "--quiet", *daemon.replay_args(), *args], capture_output=True,
                         text=True, timeout=timeout_s)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.strip().splitlines()[-1])


class ReplayProcess:
    """hisc-replay in the background; stop() ends it with SIGTERM and returns its summary."""

    def __init__(self, daemon: CaptureDaemon, *args: str):
        self.proc = subprocess.Popen([str(binary("hisc-replay")), "--quiet", *daemon.replay_args(), *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        out, err = self.proc.communicate(timeout=30)
        assert self.proc.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])


def send_udp(port: int, datagrams: list[bytes], pause_s: float = 0.0) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for d in datagrams:
            s.sendto(d, ("127.0.0.1", port))
            if pause_s:
                time.sleep(pause_s)
