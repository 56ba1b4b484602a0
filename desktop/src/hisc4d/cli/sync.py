"""`hisc4d sync`: calibrate (ground and marker planes, R_WL, R_WI, origin at the feet) and synchronise both suits to
the LiDAR by the sync jumps; caches calib.json, sync.json, the performers at the LiDAR frame times and a plot."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hisc4d.errors import HiscError, file_error

TRAJECTORY_FILE = "lidar_trajectory.tum"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sync",
        help="calibrate and synchronise a capture (jumps in the LiDAR height and the suits' heights)",
        description="Open CAPTURE (the device's log folder, a simulated capture, or a folder with an Ouster pcap, "
        "its metadata and one BVH per performer), calibrate it from its first scans and synchronise both suits' "
        "clocks to the LiDAR's from the start and end jumps. OUT gets calib.json, sync.json, "
        "<role>_at_lidar.npz (each performer at the LiDAR frame times) and sync.png (docs/refine.md).",
    )
    p.add_argument("capture", type=Path, help="the capture folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="the output folder")
    p.add_argument("--trajectory", type=Path,
                   help="LiDAR trajectory, TUM format, sensor-clock seconds (e.g. from hisc-odom); default: the "
                   f"log's ODOMETRY poses, else OUT/{TRAJECTORY_FILE}")
    p.add_argument("--up", choices=["z", "ground"], default="z",
                   help="which way is up in the trajectory: its +Z (gravity-aligned odometry, default) or the "
                   "ground normal of the calibration (a trajectory in the first scan's sensor frame)")
    p.add_argument("--wearer", help="the wearer's BVH file (folder without the device) or avatar name / index")
    p.add_argument("--second", help="the second person's BVH file or avatar name / index")
    p.add_argument("--config", type=Path, help='JSON with "calib" and "sync" objects overriding any setting')
    p.add_argument("--no-plot", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def load_config(path: Path | None) -> tuple[dict, dict]:
    if path is None:
        return {}, {}
    if not path.is_file():
        raise file_error(path, "no such config file")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise file_error(path, f"not readable JSON ({exc})") from None
    if not isinstance(doc, dict) or set(doc) - {"calib", "sync"}:
        raise file_error(path, 'must be an object with "calib" and/or "sync" objects')
    return doc.get("calib", {}), doc.get("sync", {})


def find_trajectory(args, capture):
    from hisc4d.capture.trajectory import read_tum

    if args.trajectory is not None:
        return read_tum(args.trajectory)
    if capture.odometry is not None and len(capture.odometry) >= 10:
        return capture.odometry
    cached = args.output / TRAJECTORY_FILE
    if cached.is_file():
        return read_tum(cached)
    raise HiscError(f"{args.capture}: no LiDAR trajectory: the log has no ODOMETRY poses; give --trajectory FILE "
                    "(TUM, e.g. written by build/bin/hisc-odom)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hisc4d.calib.calibrate import CalibConfig, calibrate, write_calibration
    from hisc4d.capture.folder import open_capture
    from hisc4d.sync.pipeline import SyncConfig, sync_capture, write_sync
    from hisc4d.sync.plot import plot_sync

    calib_doc, sync_doc = load_config(args.config)
    calib_cfg = CalibConfig.from_dict(calib_doc, f"{args.config} (calib)")
    capture = open_capture(args.capture, args.wearer, args.second, progress=not args.no_progress)
    trajectory = find_trajectory(args, capture)
    cal = calibrate(capture, calib_cfg)
    write_calibration(cal, args.output, calib_cfg)
    if args.up == "ground":
        r0 = trajectory.matrices()[0, :3, :3]
        sync_doc = {**sync_doc, "lidar_up": (r0 @ cal.ground.normal).tolist()}
    sync_cfg = SyncConfig.from_dict(sync_doc, f"{args.config} (sync)")
    result = sync_capture(capture, trajectory, sync_cfg)
    result.warnings = capture.warnings + result.warnings
    write_sync(result, capture, args.output, sync_cfg)
    if not args.no_plot:
        plot_sync(result, capture, args.output / "sync.png")
    for w in result.warnings:
        print(f"warning: {w}")
    print(f"{args.capture}: {capture.kind} capture, {len(trajectory)} LiDAR poses; ground {cal.lidar_height_m:.3f} m "
          f"below the sensor, gravity tilt {np.degrees(np.arccos(np.clip(cal.ground.normal @ cal.up_hint, -1, 1))):.2f}"
          " deg from the IMU's")
    print("LiDAR apexes (s): " + ", ".join(f"{a.time_s:.4f}" for a in result.lidar_apexes))
    for role, ps in result.performers.items():
        print(f"{role}: lidar = {ps.clock.offset_s:.6f} + {ps.clock.rate:.9f} x mocap ({ps.clock.ppm:+.1f} ppm), "
              f"{ps.clock.method}; {len(ps.pairs)} jumps matched, {ps.frames} frames, {ps.dropped_frames} dropped")
    print(f"-> {args.output}")
    return 0
