"""`hisc4d render`: images of both bodies in the scene (matplotlib, no OpenGL needed)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import HiscError, file_error


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="images of both bodies in the scene, frame by frame",
                       description="Write DEST/frame_NNNNN.png for evenly spaced frames: the scene mesh's vertices "
                       "around the people, each person's body (METHOD) and the second person's LiDAR points, from "
                       "above and from the side.")
    p.add_argument("output", type=Path, help="the output folder of `hisc4d refine`")
    p.add_argument("-d", "--dest", type=Path, help="where to write (default OUT/render)")
    p.add_argument("--frames", type=int, default=6, help="how many frames (default 6)")
    p.add_argument("--method", default="ours", help="baseline1, baseline2 or ours (default)")
    p.add_argument("--model", type=Path, help="SMPL model file (default: $HISC4D_BODY_MODEL, else the open model)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hisc4d.body.layer import BodyModel
    from hisc4d.export.render import render

    if not args.output.is_dir():
        raise file_error(args.output, "no such output folder")
    if args.frames < 1:
        raise HiscError("render: --frames must be at least 1")
    for path in render(args.output, args.dest or args.output / "render", args.frames, args.method,
                       BodyModel.load(args.model)):
        print(path)
    return 0
