"""The capture daemon under three times the OS1-128 1024x20 rate plus both PN Studio streams, for a minute of wall
time: every datagram sent must be in the session's manifest (zero lost), and the daemon's CPU use is read from
/proc/PID/stat (utime + stime over the run, as % of one core).

Input: a 60 s simulated capture (default simcache/gym_60 beside the checkout, made with `hisc4d sim` when missing).
Its log's lidar and IMU datagrams are replayed at 3x (3 x 1280 lidar packets/s), its two BVH files as PN Studio
broadcasts at their own 100 Hz, both looping, into `hisc-capture run --record` publishing on LCM as in the field.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hisc4d.paths import COMMON_DIR, REPO_ROOT

SIM_ARGS = ["--scene", "gym", "--duration", "60", "--seed", "0"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (fields 14 and 15 of /proc/PID/stat, after the command name)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def simulated_capture(path: Path) -> Path:
    if (path / "gt.npz").is_file():  # the simulator's last file: the capture is complete
        return path
    print(f"making the 60 s simulated capture in {path} (about 2 minutes on an idle machine)", flush=True)
    subprocess.run([str(REPO_ROOT / ".venv" / "bin" / "hisc4d"), "sim", *SIM_ARGS, "-o", str(path), "--no-progress"],
                   check=True)
    return path


def write_rig(path: Path, output: Path, sock: Path, lidar: int, imu: int, pnstudio: int, metadata: Path) -> None:
    rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
    capture = rig["capture"]
    capture["ouster"].update({"host": None, "metadata_file": str(metadata), "lidar_port": lidar, "imu_port": imu})
    capture["pnstudio"]["port"] = pnstudio
    capture.update({"bind_address": "127.0.0.1", "output_dir": str(output), "control_socket": str(sock),
                    "min_free_bytes": 1_000_000_000})
    capture["http"]["port"] = 0
    capture["button"]["device"] = None
    path.write_text(json.dumps(rig, indent=2))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    simcache = Path(os.environ.get("HISC_SIMCACHE") or REPO_ROOT.parent / "simcache")
    p.add_argument("--sim", type=Path, default=simcache / "gym_60", help="simulated capture folder")
    p.add_argument("--seconds", type=float, default=60.0, help="wall time of the replay")
    p.add_argument("--lidar-speed", type=float, default=3.0, help="times the recorded lidar and IMU rate")
    p.add_argument("--bin", type=Path, default=Path(os.environ.get("HISC_BIN_DIR") or REPO_ROOT / "build" / "bin"))
    p.add_argument("--work", type=Path, default=None, help="folder for the session (default: a temporary one)")
    p.add_argument("--no-odometry", action="store_true", help="the logger alone, without the live odometry thread")
    a = p.parse_args()
    sim = simulated_capture(a.sim)
    work = Path(tempfile.mkdtemp(prefix="hisc-bench-capture-", dir=a.work))
    try:
        return run(a, sim, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run(a, sim: Path, work: Path) -> int:
    lidar, imu, pnstudio = free_port(), free_port(), free_port()
    rig, sock, output = work / "rig.json", work / "capture.sock", work / "captures"
    write_rig(rig, output, sock, lidar, imu, pnstudio, sim / "ouster.json")
    with open(work / "daemon.out", "wb") as out, open(work / "daemon.err", "wb") as err:
        daemon = subprocess.Popen([str(a.bin / "hisc-capture"), "run", "--rig", str(rig), "--record",
                                   *(["--no-odometry"] if a.no_odometry else [])],
                                  stdout=out, stderr=err)
    while "ready" not in (work / "daemon.out").read_text():
        if daemon.poll() is not None:
            print((work / "daemon.err").read_text(), file=sys.stderr)
            return 1
        time.sleep(0.1)
    ports = ["--host", "127.0.0.1", "--lidar-port", str(lidar), "--imu-port", str(imu),
             "--pnstudio-port", str(pnstudio), "--loop", "--duration", str(a.seconds), "--quiet"]
    sensors = [str(a.bin / "hisc-replay"), "--log", str(sim / "capture.lcm"), "--streams", "lidar,imu",
               "--speed", str(a.lidar_speed), *ports]
    suits = [str(a.bin / "hisc-replay"), "--bvh", f"wearer={sim / 'wearer.bvh'}", "--bvh",
             f"second={sim / 'second.bvh'}", "--rig", str(rig), "--speed", "1", *ports]
    cpu0, t0 = cpu_seconds(daemon.pid), time.monotonic()
    replays = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for cmd in (sensors, suits)]
    replay_cpu = 0.0
    for r in replays:  # each prints one line at its end: waiting before reading cannot fill its pipe
        _, status, usage = os.wait4(r.pid, 0)
        r.returncode = os.waitstatus_to_exitcode(status)
        replay_cpu += usage.ru_utime + usage.ru_stime
    cpu1, t1 = cpu_seconds(daemon.pid), time.monotonic()
    results = [(r.stdout.read(), r.stderr.read()) for r in replays]
    for r, (_, err) in zip(replays, results):
        if r.returncode != 0:
            print(err, file=sys.stderr)
            return 1
    sent_sensors, sent_suits = (json.loads(out.strip().splitlines()[-1]) for out, _ in results)
    time.sleep(1.0)  # the last datagrams reach the writer
    daemon.send_signal(signal.SIGTERM)
    daemon.wait(60)
    [session] = sorted(output.iterdir())
    manifest = json.loads((session / "manifest.json").read_text())
    streams = manifest["streams"]

    sent = {"ouster_lidar": sent_sensors["sent"]["lidar"], "ouster_imu": sent_sensors["sent"]["imu"],
            "mocap": sent_suits["sent"]["mocap"]}
    logged = {"ouster_lidar": streams["ouster_lidar"]["count"], "ouster_imu": streams["ouster_imu"]["count"],
              "mocap": streams["mocap/wearer"]["count"] + streams["mocap/second"]["count"]}
    drops = {name: s["drops"] for name, s in streams.items()}
    wall = t1 - t0
    cpu = 100.0 * (cpu1 - cpu0) / wall
    written = sum(f["bytes"] for f in manifest["files"])
    print(f"== Capture daemon: {a.lidar_speed:g}x OS1-128 1024x20 lidar + IMU and two PN Studio streams, "
          f"{wall:.1f} s wall")
    print(f"lidar {sent['ouster_lidar'] / wall:.0f} packets/s ({sent_sensors['loops']} loops of the recording), "
          f"replay late by more than 1 ms: {sent_sensors['late_over_1ms']} datagrams, "
          f"worst {sent_sensors['max_late_ms']:.1f} ms")
    for name in sent:
        print(f"{name:13s} sent {sent[name]:8d}  logged {logged[name]:8d}  lost {sent[name] - logged[name]}")
    print(f"drops reported by the daemon: {drops}")
    print(f"written: {written / 1e9:.2f} GB in {len(manifest['files'])} files ({written / wall / 1e6:.0f} MB/s)")
    received = sum(s["count"] for s in streams.values())
    print(f"daemon CPU: {cpu:.1f} % of one core (utime + stime {cpu1 - cpu0:.1f} s over {wall:.1f} s), "
          f"{1e6 * (cpu1 - cpu0) / max(received, 1):.1f} us per datagram logged")
    print(f"hisc-replay CPU (both): {100.0 * replay_cpu / wall:.1f} % of one core")
    print(f"machine: load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    lost = any(sent[n] != logged[n] for n in sent) or any(drops.values())
    if lost:
        print("FAILED: datagrams were lost", file=sys.stderr)
    return 1 if lost else 0


if __name__ == "__main__":
    sys.exit(main())
