"""`hisc4d ouster dump`: decode an Ouster pcap or LCM log into the arrays of the shared reference decodes."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hisc4d.errors import file_error
from hisc4d.io.ouster.source import DecodeResult, decode
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut


def add_parser(sub) -> None:
    p = sub.add_parser("ouster", help="inspect Ouster recordings", description="Inspect Ouster recordings.")
    verbs = p.add_subparsers(dest="ouster_verb", metavar="ACTION", required=True)
    d = verbs.add_parser(
        "dump",
        help="decode a pcap or LCM log into an .npz of frames and IMU samples",
        description="Decode a pcap/pcapng (IP fragments reassembled) or this project's LCM log into OUT.npz with "
        "frame_id, xyz, range, timestamp, measurement_id, status, frame_complete, imu_ts, imu_accel, imu_gyro, "
        "profile and lidar_mode (columns in the sensor's staggered order, XYZ in the sensor frame).",
    )
    d.add_argument("input", type=Path, help="pcap, pcapng or LCM log")
    d.add_argument("--meta", type=Path, help="sensor metadata JSON (default: the log's own, or INPUT.json)")
    d.add_argument("-o", "--output", type=Path, required=True, help="the .npz to write")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.set_defaults(run=run_dump)
    pl = verbs.add_parser("plot", help="picture of one frame: range image and top view (PNG)",
                          description="Decode INPUT and draw its first complete frame (or the frame given).")
    pl.add_argument("input", type=Path, help="pcap, pcapng or LCM log")
    pl.add_argument("--meta", type=Path, help="sensor metadata JSON (default: the log's own, or INPUT.json)")
    pl.add_argument("--frame", type=int, help="frame id to draw (default: the first complete frame)")
    pl.add_argument("-o", "--output", type=Path, required=True, help="the .png to write")
    pl.set_defaults(run=run_plot)


def dump_arrays(result: DecodeResult) -> dict[str, np.ndarray]:
    info, frames = result.info, result.frames
    h, w = info.pixels_per_column, info.columns_per_frame
    rng = np.stack([f.range for f in frames]) if frames else np.zeros((0, h, w), np.uint32)
    return {
        "frame_id": np.array([f.frame_id for f in frames], np.int64),
        "xyz": cartesian(rng, make_xyz_lut(info)),
        "range": rng,
        "timestamp": np.stack([f.timestamp for f in frames]) if frames else np.zeros((0, w), np.uint64),
        "measurement_id": np.stack([f.measurement_id for f in frames]) if frames else np.zeros((0, w), np.uint16),
        "status": np.stack([f.status for f in frames]) if frames else np.zeros((0, w), np.uint32),
        "frame_complete": np.array([f.complete for f in frames], bool),
        "imu_ts": result.imu.ts,
        "imu_accel": result.imu.accel,
        "imu_gyro": result.imu.gyro,
        "profile": np.array(info.lidar_profile),
        "lidar_mode": np.array(info.lidar_mode),
    }


def run_dump(args: argparse.Namespace) -> int:
    path: Path = args.input
    if not path.is_file():
        raise file_error(path, "no such file")
    with tqdm(total=path.stat().st_size, unit="B", unit_scale=True, desc=path.name, leave=False,
              disable=args.no_progress or None) as bar:
        result = decode(path, args.meta, progress=bar.update)
    stats = result.stats
    if stats.lidar_packets == 0 and stats.imu_packets == 0:
        if stats.damage:
            raise file_error(path, stats.damage)
        if stats.datagrams == 0:
            raise file_error(path, "an empty capture: it holds no packets")
        raise file_error(path, f"no Ouster packets among its {stats.datagrams} datagrams (wrong --meta?)")
    np.savez(args.output, **dump_arrays(result))
    print(f"{path}: {stats.summary()}; wrote {args.output}")
    if stats.damage:
        print(f"hisc4d: warning: {stats.damage}", file=sys.stderr)
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from hisc4d.viz.ouster import plot_frame

    result = decode(args.input, args.meta)
    frames = result.frames
    if args.frame is not None:
        frames = [f for f in frames if f.frame_id == args.frame]
        if not frames:
            raise file_error(args.input, f"no frame {args.frame}")
    if not frames:
        raise file_error(args.input, "no lidar frame to draw")
    frame = next((f for f in frames if f.complete), frames[0])
    xyz = cartesian(frame.range, make_xyz_lut(result.info))
    plot_frame(result.info, frame, xyz, args.output, args.input.name)
    print(f"{args.input}: frame {frame.frame_id} drawn to {args.output}")
    return 0
