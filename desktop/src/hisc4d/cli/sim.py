"""`hisc4d sim`: a simulated capture of the rig in one of the built-in scenes, with its ground truth; and
`hisc4d sim-render`: scan frames of such a capture in the world with both ground-truth bodies."""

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
        "capture.lcm as the device writes it, wearer.bvh and second.bvh, scene.ply, gt.npz and top_view.png. "
        "Deterministic for a seed. Draw its scan frames with hisc4d sim-render DIR.",
    )
    p.add_argument("--scene", choices=SCENE_NAMES, help="the scene")
    p.add_argument("--duration", type=float, default=60.0, help="seconds (default 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-o", "--output", type=Path, help="the folder to write")
    p.add_argument("--list-scenes", action="store_true", help="list the scenes and exit")
    p.add_argument("--no-pcap", action="store_true",
                   help="skip ouster.pcap (half the disk); capture.lcm carries the same lidar datagrams")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)

    r = sub.add_parser(
        "sim-render",
        help="draw scan frames of a simulated capture in the world with both ground-truth bodies",
        description="Decode a few scan frames from DIR/capture.lcm (this project's decoder), place every column in "
        "the world with the ground-truth LiDAR pose at its firing time (DIR/gt.npz) and draw them from above, behind "
        "the wearer and to the side: points coloured by height, the second person's points and the wearer's own "
        "highlighted, both ground-truth bodies as meshes. The frames are spread over the capture, each the one of its "
        "stretch in which the second person shows most.",
    )
    r.add_argument("capture", type=Path, metavar="DIR", help="a folder written by hisc4d sim")
    r.add_argument("--frames", type=int, default=3, help="how many frames (default 3, at most 9)")
    r.add_argument("-o", "--output", type=Path, required=True, help="the PNG to write")
    r.set_defaults(run=run_render)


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

    r = simulate_capture(args.scene, args.duration, args.seed, args.output, progress=not args.no_progress,
                         pcap=not args.no_pcap)
    print(f"{args.scene}: {r.duration_s:.1f} s, {r.frames} LiDAR frames, {r.lidar_packets} lidar and "
          f"{r.imu_packets} IMU packets -> {r.out_dir}")
    return 0


def run_render(args: argparse.Namespace) -> int:
    if not 1 <= args.frames <= 9:
        raise HiscError(f"sim-render: --frames {args.frames} is outside 1..9")
    from hisc4d.viz.sim import render_capture

    views = render_capture(args.capture, args.output, args.frames)
    print(f"{len(views)} frames of {args.capture} -> {args.output}")
    return 0
