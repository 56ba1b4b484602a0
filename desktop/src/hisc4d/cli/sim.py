"""`hisc4d sim`: a simulated capture of the rig in one of the built-in scenes, with its ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import HiscError


def add_parser(sub) -> None:
    from hisc4d.sim.scenes import SCENE_NAMES

    p = sub.add_parser(
        "sim",
        help="simulate a capture: the rig's LiDAR and suits in a built-in scene, with ground truth",
        description="Simulate a capture (docs/simulation.md): DIR gets ouster.pcap + ouster.json, the LCM log "
        "capture.lcm as the device writes it, scene.ply, gt.npz and top_view.png. Deterministic for a seed.",
    )
    p.add_argument("--scene", choices=SCENE_NAMES, help="the scene")
    p.add_argument("--duration", type=float, default=60.0, help="seconds (default 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", type=Path, help="the folder to write")
    p.add_argument("--list-scenes", action="store_true", help="list the scenes and exit")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hisc4d.sim.scenes import SCENE_NAMES, make_scene

    if args.list_scenes:
        for name in SCENE_NAMES:
            s = make_scene(name, args.seed)
            print(f"{name:9s} {s.floor_area_m2:7.0f} m^2 floor, {len(s.faces):7,} triangles, route "
                  f"{len(s.route.points)} waypoints")
        return 0
    if args.scene is None or args.output is None:
        raise HiscError("sim: give --scene and -o DIR (or --list-scenes)")
    if not 5.0 <= args.duration <= 1800.0:
        raise HiscError(f"sim: --duration {args.duration} s is outside 5..1800 s")
    from hisc4d.sim.capture import simulate_capture

    r = simulate_capture(args.scene, args.duration, args.seed, args.output, progress=not args.no_progress)
    print(f"{args.scene}: {r.duration_s:.1f} s, {r.frames} LiDAR frames, {r.lidar_packets} lidar and "
          f"{r.imu_packets} IMU packets -> {r.out_dir}")
    return 0
