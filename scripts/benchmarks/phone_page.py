"""The phone page's feed: bytes per second of GET /api/events (server-sent status at 5 Hz and map at 1 Hz) read by
one Python client for 20 s while a simulated capture is replayed at its recorded rate into hisc-capture (not
recording: the page's idle view, odometry and live map running), and the daemon's extra CPU for serving it: its
utime + stime from /proc/PID/stat over 20 s with the client connected against 20 s without, and (less noisy, as
the odometry's share varies with how many scans it skips) the CPU of the threads that were idle without a client
(the HTTP server's workers: /proc/PID/task/TID/stat).

Input: a simulated capture folder (default: $HISC4D_SIM_CAPTURE, else the tests' cached 15 s gym capture).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

from hisc4d.paths import COMMON_DIR, REPO_ROOT

DEFAULT_CAPTURE = Path(os.environ.get("HISC4D_SIM_CAPTURE",
                                      "/tmp/pytest-of-root/hisc4d-sim-scene-gym-duration-15-seed-0"))


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (fields 14 and 15 of /proc/PID/stat, after the command name)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def thread_cpu(pid: int) -> dict[int, float]:
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            out[int(task.name)] = cpu_seconds_of(task / "stat")
        except (FileNotFoundError, ProcessLookupError):
            pass
    return out


def cpu_seconds_of(stat: Path) -> float:
    fields = stat.read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def read_events(url: str, seconds: float, counts: dict) -> None:
    """Reads the event stream for `seconds`, counting bytes and events by name."""
    end = time.monotonic() + seconds
    with urllib.request.urlopen(url, timeout=10) as r:
        while time.monotonic() < end:
            line = r.readline()
            if not line:
                break
            counts["bytes"] += len(line)
            if line.startswith(b"event: "):
                name = line[7:].strip().decode()
                counts[name] = counts.get(name, 0) + 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--capture", type=Path, default=DEFAULT_CAPTURE)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--bin", type=Path, default=Path(os.environ.get("HISC_BIN_DIR", REPO_ROOT / "build" / "bin")))
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="hisc-bench-phone-") as tmp:
        tmp = Path(tmp)
        lidar, imu, pns, http = free_port(), free_port(), free_port(), free_port(socket.SOCK_STREAM)
        rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
        c = rig["capture"]
        c["ouster"].update({"host": None, "metadata_file": str(args.capture / "ouster.json"), "lidar_port": lidar,
                            "imu_port": imu})
        c["pnstudio"]["port"] = pns
        c.update({"bind_address": "127.0.0.1", "output_dir": str(tmp / "out"), "control_socket": str(tmp / "sock"),
                  "lcm_url": ""})
        c["http"].update({"bind": "127.0.0.1", "port": http})
        c["button"]["device"] = None
        (tmp / "rig.json").write_text(json.dumps(rig))
        daemon = subprocess.Popen([str(args.bin / "hisc-capture"), "run", "--rig", str(tmp / "rig.json")],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        daemon.stdout.readline()  # "ready ..."
        replay = subprocess.Popen([str(args.bin / "hisc-replay"), "--quiet", "--log", str(args.capture / "capture.lcm"),
                                   "--host", "127.0.0.1", "--lidar-port", str(lidar), "--imu-port", str(imu),
                                   "--pnstudio-port", str(pns), "--rig", str(tmp / "rig.json"), "--speed", "1",
                                   "--loop"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(8.0)  # the odometry started and the map has cells
            t0, c0, threads0 = time.monotonic(), cpu_seconds(daemon.pid), thread_cpu(daemon.pid)
            time.sleep(args.seconds)
            without = (cpu_seconds(daemon.pid) - c0) / (time.monotonic() - t0)
            threads1 = thread_cpu(daemon.pid)
            idle = {t for t, c in threads1.items() if c == threads0.get(t)}

            counts = {"bytes": 0}
            t0, c0 = time.monotonic(), cpu_seconds(daemon.pid)
            reader = threading.Thread(target=read_events,
                                      args=(f"http://127.0.0.1:{http}/api/events", args.seconds, counts))
            reader.start()
            reader.join()
            elapsed = time.monotonic() - t0
            with_client = (cpu_seconds(daemon.pid) - c0) / elapsed
            threads2 = thread_cpu(daemon.pid)
            serving = sum(threads2.get(t, threads1[t]) - threads1[t] for t in idle) / elapsed
            with urllib.request.urlopen(f"http://127.0.0.1:{http}/api/map?since=0", timeout=5) as r:
                live_map = json.loads(r.read())
        finally:
            replay.terminate()
            replay.wait()
            daemon.terminate()
            daemon.wait()
    print(f"/api/events: {counts['bytes'] / elapsed / 1000:.1f} kB/s over {elapsed:.1f} s "
          f"({counts.get('status', 0)} status, {counts.get('map', 0)} map events); map at the end: "
          f"{len(live_map['cells']) // 2} cells, {len(live_map['trajectory']) // 2} trajectory points, "
          f"{len(live_map['scan']) // 2} scan points")
    print(f"daemon CPU: {100 * without:.1f} % of a core without a client, {100 * with_client:.1f} % with one "
          f"(difference {100 * (with_client - without):+.1f} %); threads idle without a client: "
          f"{100 * serving:.2f} % of a core while serving it")


if __name__ == "__main__":
    main()
