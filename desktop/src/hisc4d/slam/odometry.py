"""The front end: the device's LiDAR-inertial odometry `hisc-odom` (C++, device/src/odometry), run on the whole
capture; its TUM trajectory (pose at each scan's end) is what the back end starts from."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from hisc4d.capture.device_log import log_files
from hisc4d.errors import HiscError
from hisc4d.paths import REPO_ROOT
from hisc4d.slam.scans import CaptureFiles
from hisc4d.slam.trajectory import Trajectory, read_tum

ENV_VAR = "HISC_ODOM"


def odometry_executable(explicit: str | Path | None = None) -> Path:
    """--odom-bin, else $HISC_ODOM, else the repository's build/bin/hisc-odom, else hisc-odom on PATH."""
    def runnable(path) -> bool:
        return Path(path).is_file() and os.access(path, os.X_OK)

    if explicit is not None:
        if runnable(explicit):
            return Path(explicit)
        raise HiscError(f"{explicit}: no such executable (--odom-bin)")
    env = os.environ.get(ENV_VAR)
    if env:
        if runnable(env):
            return Path(env)
        raise HiscError(f"{env}: no such executable (${ENV_VAR})")
    default = REPO_ROOT / "build" / "bin" / "hisc-odom"
    if runnable(default):
        return default
    found = shutil.which("hisc-odom")
    if found:
        return Path(found)
    raise HiscError("hisc-odom not found: build it (cmake --build build --target hisc-odom), set "
                    f"${ENV_VAR} or --odom-bin, or give a trajectory with --odom TUM")


def run_odometry(capture: Path, files: CaptureFiles, out_tum: Path, executable: str | Path | None = None
                 ) -> Trajectory:
    """Runs hisc-odom on the capture and reads the trajectory it writes. A capture folder's LCM logs (every file
    of a device session, in recording order) are preferred: they hold the IMU packets (the simulator's pcap holds
    only the lidar's)."""
    exe = odometry_executable(executable)
    logs = log_files(Path(capture)) if Path(capture).is_dir() else []
    if logs:
        files = CaptureFiles(tuple(logs), None, True)
    # Written aside and moved into place when whole: a crashed run must leave nothing a rerun would reuse.
    partial = Path(out_tum).with_name(Path(out_tum).name + ".partial")
    cmd = [str(exe)]
    if files.is_log:
        for log in files.lidar:
            cmd += ["--log", str(log)]
    else:
        cmd += [str(f) for f in files.lidar]
        if files.meta is not None:
            cmd += ["--meta", str(files.meta)]
    cmd += ["-o", str(partial), "--progress"]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=None, text=True)
    if proc.returncode != 0:
        partial.unlink(missing_ok=True)
        raise HiscError(f"{exe.name} failed on {files.name} (exit {proc.returncode}; its message is above)")
    try:
        trajectory = read_tum(partial)
    except HiscError:
        partial.unlink(missing_ok=True)
        raise
    partial.replace(out_tum)
    return trajectory
