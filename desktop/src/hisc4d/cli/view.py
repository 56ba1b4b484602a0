"""`hisc4d view`: OUT's results in the Rerun viewer, or saved as a recording (`--save FILE.rrd`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import HiscError, file_error


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="both people in the scene in a 3-D viewer (Rerun)",
                       description="Log the scene mesh, the LiDAR path, both bodies (METHOD) and the second person's "
                       "points frame by frame to Rerun: a viewer is spawned, or with --save the recording is written "
                       "(open it with `rerun FILE.rrd`; saving needs no display).")
    p.add_argument("output", type=Path, help="the output folder of `hisc4d refine`")
    p.add_argument("--method", default="ours", help="baseline1, baseline2 or ours (default)")
    p.add_argument("--every", type=int, default=1, help="every N-th frame (default 1)")
    p.add_argument("--save", type=Path, help="write the recording to this .rrd file instead of spawning a viewer")
    p.add_argument("--model", type=Path, help="SMPL model file (default: $HISC4D_BODY_MODEL, else the open model)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hisc4d.body.layer import BodyModel
    from hisc4d.export.view import record

    if not args.output.is_dir():
        raise file_error(args.output, "no such output folder")
    if args.every < 1:
        raise HiscError("view: --every must be at least 1")
    record(args.output, args.method, args.every, args.save, BodyModel.load(args.model))
    if args.save is not None:
        print(args.save)
    return 0
