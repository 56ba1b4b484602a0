"""The front end a device session already holds: hisc-capture runs the same odometry as hisc-odom live on the NUC
and logs each scan's pose on the ODOMETRY channel (sensor clock, scan end: the time base of hisc-odom's TUM, to
the nanosecond). `hisc4d map` uses it instead of running hisc-odom again when it is usable:

- it covers the capture's scans: its first pose (of any state) within `max_gap_s` of the first scan's end, its
  last within `max_gap_s` of the last scan's end;
- after the initialising poses at the start (hisc-odom's TUM leaves those out too) no pose is lost (the live
  filter also reports a diverged scan as lost) or initialising again (a restart: a new world frame);
- no gap between consecutive poses (scans the live thread skipped when it fell behind) is longer than
  `max_gap_s`.

MAX_GAP_S = 0.5: the poses inside a gap are interpolated (slerp, linear position). Walking at 1.5 m/s that is
0.75 m, under half the 2 m between keyframes, and a keyframe never falls on a pose after a gap
(`keyframes.deskew_ready`), so no keyframe scan is deskewed across one; a longer gap spans a head turn
(90 degrees in half a second and back) that interpolation would cut short in the frames between keyframes.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.errors import HiscError
from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.msgs import odometry_pose_t
from hisc4d.slam.lcm_walk import log_events, raw_packet_payload
from hisc4d.slam.trajectory import Trajectory

MAX_GAP_S = 0.5
ODOMETRY = b"ODOMETRY"
LIDAR = b"OUSTER_LIDAR"


@dataclass
class LoggedOdometry:
    times_ns: np.ndarray   # (N,) int64, sensor clock, scan end
    frame_ids: np.ndarray  # (N,) int64
    poses: np.ndarray      # (N, 4, 4) world_T_sensor
    states: np.ndarray     # (N,) int8, odometry_pose_t.STATE_*
    skipped: np.ndarray    # (N,) int32, scans skipped right before each pose
    first_scan_ns: int     # the capture's first and last scan ends (from its lidar packets)
    last_scan_ns: int


@dataclass
class FrontEnd:
    trajectory: Trajectory | None  # None: not usable
    note: str                      # why not, or what it is


def read_logged_odometry(logs: list[Path], info: SensorInfo, max_gap_s: float = MAX_GAP_S) -> LoggedOdometry | None:
    """The ODOMETRY poses of the session's logs and its first and last scan end. None when the log holds no pose
    within `max_gap_s` of its first scan (a simulator's log has none: the walk stops there, not at the end)."""
    fmt = make_packet_format(info)
    period_ns = round(1e9 / info.fps)
    col_ns = period_ns / info.columns_per_frame
    rows, first_scan, last_lidar = [], None, None
    decode = odometry_pose_t.decode

    def scan_end_ns(view, path) -> int:
        p = raw_packet_payload(view, path)
        stamp = struct.unpack_from("<Q", p, fmt.packet_header)[0]
        return int(stamp - fmt.first_measurement_id(p) * col_ns + period_ns)

    for path in logs:
        for channel, data in log_events(path, {ODOMETRY, LIDAR}):
            if channel == LIDAR:
                last_lidar = (data, path)
                if first_scan is None:
                    first_scan = scan_end_ns(data, path)
                elif not rows and last_lidar is not None and scan_end_ns(data, path) > first_scan + max_gap_s * 1e9 \
                        + 2 * period_ns:
                    return None
                continue
            try:
                o = decode(bytes(data))
            except (ValueError, struct.error) as exc:
                raise HiscError(f"{path}: an ODOMETRY event cannot be decoded ({exc})") from None
            w, x, y, z = o.orientation
            rows.append((o.sensor_time_ns, o.frame_id, o.state, o.skipped_scans, *o.position, x, y, z, w))
    if not rows or first_scan is None:
        return None
    a = np.array(rows, np.float64)
    ints = np.array([r[:4] for r in rows], np.int64)
    q = a[:, 7:11]
    poses = np.tile(np.eye(4), (len(a), 1, 1))
    norms = np.linalg.norm(q, axis=1)
    good = np.isfinite(a[:, 4:11]).all(1) & (norms > 1e-6)
    poses[good, :3, :3] = Rotation.from_quat(q[good] / norms[good, None]).as_matrix()
    poses[:, :3, 3] = a[:, 4:7]
    states = ints[:, 2].astype(np.int8)
    states[~good] = odometry_pose_t.STATE_LOST  # a pose that is not a pose is no better than a lost one
    last_scan = scan_end_ns(*last_lidar)
    return LoggedOdometry(ints[:, 0], ints[:, 1], poses, states, ints[:, 3].astype(np.int32), first_scan, last_scan)


def check_usable(o: LoggedOdometry | None, max_gap_s: float = MAX_GAP_S) -> FrontEnd:
    """The logged trajectory (initialising poses at the start left out), or None with the reason it is not used."""
    if o is None:
        return FrontEnd(None, f"the log holds no live odometry (ODOMETRY) from its first {max_gap_s:g} s")
    gap_ns = max_gap_s * 1e9
    init = odometry_pose_t.STATE_INITIALIZING
    started = np.flatnonzero(o.states != init)
    if len(started) < 2:
        return FrontEnd(None, "the live odometry never left its initialisation")
    s = started[0]

    def at(i) -> str:
        return f"{(o.times_ns[i] - o.first_scan_ns) * 1e-9:.2f} s into the capture"

    bad = np.flatnonzero(o.states[s:] == odometry_pose_t.STATE_LOST)
    if len(bad):
        return FrontEnd(None, f"the live odometry was lost {at(s + bad[0])}")
    again = np.flatnonzero(o.states[s:] == init)
    if len(again):
        return FrontEnd(None, f"the live odometry started again {at(s + again[0])}")
    dt = np.diff(o.times_ns)
    if (dt <= 0).any():
        return FrontEnd(None, f"the live odometry's times do not increase {at(int(np.flatnonzero(dt <= 0)[0]) + 1)}")
    if o.times_ns[0] - o.first_scan_ns > gap_ns:
        return FrontEnd(None, f"the live odometry starts {(o.times_ns[0] - o.first_scan_ns) * 1e-9:.2f} s after the "
                              "first scan")
    if o.last_scan_ns - o.times_ns[-1] > gap_ns:
        return FrontEnd(None, f"the live odometry ends {(o.last_scan_ns - o.times_ns[-1]) * 1e-9:.2f} s before the "
                              "last scan")
    if len(dt) and dt.max() > gap_ns:
        i = int(np.argmax(dt))
        return FrontEnd(None, f"the live odometry skipped {dt[i] * 1e-9:.2f} s of scans {at(i + 1)} (more than "
                              f"{max_gap_s:g} s)")
    keep = slice(s, None)
    skipped = int(o.skipped[s + 1:].sum())
    trajectory = Trajectory(o.times_ns[keep] * 1e-9, o.poses[keep])
    return FrontEnd(trajectory, f"{len(o.times_ns) - s} live poses, {skipped} scans skipped, longest gap "
                                f"{dt[s:].max() * 1e-9:.2f} s")


def write_tum_ns(path: Path, times_ns: np.ndarray, poses: np.ndarray, comment: str) -> None:
    """TUM with the times printed from integer nanoseconds as hisc-odom does (a float64 of a Unix-epoch time in
    seconds keeps only about 0.2 us)."""
    q = Rotation.from_matrix(poses[:, :3, :3]).as_quat()
    lines = ["# time x y z qx qy qz qw", f"# {comment}"]
    for t, p, r in zip(times_ns.tolist(), poses[:, :3, 3], q):
        lines.append(f"{t // 1_000_000_000}.{t % 1_000_000_000:09d} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} "
                     f"{r[0]:.9f} {r[1]:.9f} {r[2]:.9f} {r[3]:.9f}")
    Path(path).write_text("\n".join(lines) + "\n")


def device_front_end(logs: list[Path], info: SensorInfo, out_tum: Path, max_gap_s: float = MAX_GAP_S) -> FrontEnd:
    """The session's live odometry written to `out_tum` when usable (see the module's docstring)."""
    logged = read_logged_odometry(logs, info, max_gap_s)
    front = check_usable(logged, max_gap_s)
    if front.trajectory is not None:
        s = len(logged.times_ns) - len(front.trajectory)
        partial = out_tum.with_name(out_tum.name + ".partial")
        write_tum_ns(partial, logged.times_ns[s:], logged.poses[s:],
                     f"hisc4d map: the device's live odometry (ODOMETRY channel of {logs[0].parent})")
        partial.replace(out_tum)
    return front
