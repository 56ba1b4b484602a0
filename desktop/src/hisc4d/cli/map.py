"""`hisc4d map`: SLAM of a capture with loop closure, the global map and the scene mesh (docs/refine.md, SLAM)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import HiscError


def add_parser(sub) -> None:
    p = sub.add_parser(
        "map",
        help="SLAM with loop closure: trajectory, global map and scene mesh of a capture",
        description="Take the device's live odometry from a session's log (its ODOMETRY channel, where it covers "
        "the capture without losing track or skipping over 0.5 s), else run the LiDAR-inertial odometry (hisc-odom) "
        "over CAPTURE (a capture folder, a pcap with its .json, or the device's LCM log), then keyframes, Scan Context loop candidates verified by ICP, pose graph "
        "optimisation, the voxel map and its Poisson mesh. OUT gets traj_odom.txt, traj_slam.txt (TUM), "
        "keyframes.npz, keyframe_clouds.npz, loops.json, pose_graph.json, map.ply, scene_mesh.ply, "
        "trajectory_top.png and timing.json; a rerun reuses what OUT already holds (--force recomputes).",
    )
    p.add_argument("capture", type=Path, help="capture folder, pcap or LCM log")
    p.add_argument("-o", "--output", type=Path, required=True, help="the folder to write (cache of every stage)")
    p.add_argument("--odom", type=Path, help="use this TUM trajectory (pose at scan end, sensor clock) instead "
                   "of running hisc-odom")
    p.add_argument("--odom-bin", type=Path, help="the hisc-odom executable (default: $HISC_ODOM, build/bin)")
    p.add_argument("--rerun-odometry", action="store_true", help="run hisc-odom even where the device session's "
                   "log holds a usable live odometry (its ODOMETRY channel, used by default)")
    p.add_argument("--workers", type=int, help="processes for the keyframes and loop checks (default: the CPUs, "
                   "at most 4; 1 = one by one in this process)")
    p.add_argument("--keyframe-distance", type=float, default=2.0, help="m between keyframes (default 2.0)")
    p.add_argument("--keyframe-angle", type=float, default=20.0, help="degrees between keyframes (default 20)")
    p.add_argument("--voxel", type=float, default=0.05, help="map voxel in m (default 0.05)")
    p.add_argument("--sc-threshold", type=float, default=0.2, help="Scan Context distance to accept (default 0.2)")
    p.add_argument("--loop-gap", type=float, default=20.0, help="s: a loop joins places visited at least this "
                   "long apart (default 20)")
    p.add_argument("--odom-drift", type=float, nargs=2, metavar=("PCT", "DEG_PER_M"),
                   help="the front end's drift, one sigma: %% of the distance travelled and degrees of rotation a "
                   "metre; weighs the odometry against the loops and gates loops that disagree with it (default: "
                   "0.5 0.02 for hisc-odom and the device's odometry, 3 0.5 for a trajectory given by --odom)")
    p.add_argument("--no-mesh", action="store_true", help="skip the scene mesh")
    p.add_argument("--force", action="store_true", help="recompute every stage")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from hisc4d.slam.consistency import FrontEndDrift
    from hisc4d.slam.pipeline import SlamParams, run_slam, summary

    if not args.capture.exists():
        raise HiscError(f"{args.capture}: no such capture")
    if args.odom is not None and not args.odom.is_file():
        raise HiscError(f"{args.odom}: no such trajectory file (--odom)")
    for name in ("keyframe_distance", "keyframe_angle", "voxel", "sc_threshold", "loop_gap"):
        if not getattr(args, name) > 0:
            raise HiscError(f"map: --{name.replace('_', '-')} must be positive")
    if args.odom_drift is not None and not (args.odom_drift[0] > 0 and args.odom_drift[1] > 0):
        raise HiscError("map: --odom-drift takes two positive numbers (PCT DEG_PER_M)")
    if args.workers is not None and args.workers < 1:
        raise HiscError("map: --workers must be at least 1")
    if args.output.exists() and not args.output.is_dir():
        raise HiscError(f"{args.output}: not a folder")
    base = SlamParams()
    params = SlamParams(
        keyframes=replace(base.keyframes, distance_m=args.keyframe_distance, angle_deg=args.keyframe_angle),
        scan_context=replace(base.scan_context, threshold=args.sc_threshold, exclude_recent_s=args.loop_gap),
        loops=base.loops,
        map=replace(base.map, voxel_m=args.voxel),
        mesh=not args.no_mesh,
        drift=None if args.odom_drift is None else FrontEndDrift(translation_pct=args.odom_drift[0],
                                                                 rotation_deg_per_m=args.odom_drift[1]),
    )
    result = run_slam(args.capture, args.output, odom_tum=args.odom, odom_bin=args.odom_bin, params=params,
                      force=args.force, progress=not args.no_progress, workers=args.workers,
                      rerun_odometry=args.rerun_odometry)
    print(f"{args.capture}: {summary(result)}")
    return 0
