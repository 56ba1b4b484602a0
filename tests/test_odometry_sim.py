"""The device's odometry (hisc-odom) and live jump detector (hisc-jumps) on a simulated capture: the start and end
jumps found on the LiDAR height and on the wearer's PN Studio hips height within 50 ms of their true apexes.

Set HISC_ODOMETRY_SIM to an existing capture directory to skip simulating one, and HISC_BIN to the folder of the
tools when they are not built in build/bin."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hisc4d.mocap.bvh import forward_kinematics, read_bvh

TOLERANCE_S = 0.05


@pytest.fixture(scope="module")
def tools(bin_dir) -> Path:
    d = Path(os.environ.get("HISC_BIN", bin_dir))
    for name in ("hisc-odom", "hisc-jumps"):
        if not (d / name).is_file():
            pytest.fail(f"{d / name} is missing: build the device tools")
    return d


@pytest.fixture(scope="module")
def capture(sim_gym20) -> Path:
    existing = os.environ.get("HISC_ODOMETRY_SIM")
    return Path(existing) if existing else sim_gym20


def jumps(tools: Path, samples: Path, *args: str) -> list[dict]:
    out = subprocess.run([str(tools / "hisc-jumps"), str(samples), "--end-after", "5", *args], check=True,
                         capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines()]


def latest(events: list[dict], kind: str) -> float:
    """The apex of the last event of a kind: a later event of the same kind replaces an earlier one."""
    times = [e["peak_time_s"] for e in events if e["kind"] == kind]
    assert times, f"no {kind} jump in {events}"
    return times[-1]


def test_jumps_on_the_lidar_height(tools, capture, tmp_path):
    gt = np.load(capture / "gt.npz")
    clock = float(gt["sensor_clock_start_ns"]) * 1e-9
    trajectory = tmp_path / "odometry.txt"
    subprocess.run([str(tools / "hisc-odom"), str(capture / "capture.lcm"), "-o", str(trajectory)], check=True,
                   capture_output=True)
    events = jumps(tools, trajectory, "--tum")
    assert abs(latest(events, "start") - clock - float(gt["start_jump_apex_s"])) < TOLERANCE_S
    assert abs(latest(events, "end") - clock - float(gt["end_jump_apex_s"])) < TOLERANCE_S


def test_jumps_on_the_wearer_hips_height(tools, capture, tmp_path):
    gt = np.load(capture / "gt.npz")
    offset_s, rate = (float(v) for v in gt["wearer_mocap_clock"])  # lidar_time = offset + mocap_time * rate
    bvh = read_bvh(capture / "wearer.bvh")
    hips = forward_kinematics(bvh, scale=0.01).positions[:, bvh.names.index("Hips"), 1]  # Y up, metres
    # The suit's frame counter starts at the first frame after the LiDAR's time 0 (hisc4d.sim.motion).
    first = math.ceil((0.0 - offset_s) / rate / bvh.frame_time - 1e-9)
    mocap_time = (first + np.arange(len(hips))) * bvh.frame_time
    samples = tmp_path / "hips.txt"
    np.savetxt(samples, np.column_stack([mocap_time, hips]), fmt="%.6f")
    events = jumps(tools, samples, "--stream", "wearer")
    assert abs(offset_s + latest(events, "start") * rate - float(gt["start_jump_apex_s"])) < TOLERANCE_S
    assert abs(offset_s + latest(events, "end") * rate - float(gt["end_jump_apex_s"])) < TOLERANCE_S
