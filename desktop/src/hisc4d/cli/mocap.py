"""`hisc4d mocap convert`: a BVH file (PN Studio, Axis Neuron, CMU, 100STYLE, DAZ skeletons) to AMASS-style SMPL."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hisc4d.body.model_file import GENDERS, find_model_file, read_model_file
from hisc4d.mocap.bvh import read_bvh
from hisc4d.mocap.smpl_convert import (
    SKELETONS_FILE,
    bvh_to_smpl,
    check_frame_rate,
    detect_skeleton,
    load_skeleton_maps,
    smpl_rest_joints_of,
)
from hisc4d.errors import HiscError


def add_parser(sub) -> None:
    p = sub.add_parser("mocap", help="motion capture files", description="Motion capture files.")
    verbs = p.add_subparsers(dest="mocap_verb", metavar="ACTION", required=True)
    c = verbs.add_parser(
        "convert",
        help="BVH to SMPL pose and translation (AMASS-style .npz)",
        description="Convert a BVH file to SMPL: OUT.npz with poses (N, 72) axis-angle, trans (N, 3) m, betas (10,), "
        f"gender and mocap_framerate. The skeleton is recognised by its joint names ({SKELETONS_FILE.name}); "
        "global rotations are copied with a rest-pose correction.",
    )
    c.add_argument("input", type=Path, help="the .bvh file")
    c.add_argument("-o", "--output", type=Path, required=True, help="the .npz to write")
    c.add_argument("--skeleton", help="skeleton map by name (default: recognised from the joint names)")
    c.add_argument("--model", type=Path, help="SMPL model file or folder (default: $HISC4D_BODY_MODEL or the open one)")
    c.add_argument("--gender", choices=GENDERS, default="neutral")
    c.set_defaults(run=run_convert)


def run_convert(args: argparse.Namespace) -> int:
    bvh = read_bvh(args.input)
    check_frame_rate(bvh)
    if args.skeleton:
        maps = {m.name: m for m in load_skeleton_maps()}
        if args.skeleton not in maps:
            raise HiscError(f"unknown skeleton map '{args.skeleton}' (one of {', '.join(maps)})")
        skeleton = maps[args.skeleton]
    else:
        skeleton = detect_skeleton(bvh)
    model = read_model_file(find_model_file(args.model, args.gender))
    motion = bvh_to_smpl(bvh, smpl_rest_joints_of(model), skeleton)
    np.savez(
        args.output,
        poses=motion.poses,
        trans=motion.trans,
        betas=np.zeros(10),
        gender=np.array(model.gender),
        mocap_framerate=np.array(motion.frame_rate),
        skeleton=np.array(motion.skeleton),
        source_units_m=np.array(motion.scale),
    )
    print(f"{args.input}: {bvh.frame_count} frames at {motion.frame_rate:.2f} Hz, {motion.skeleton} skeleton "
          f"({motion.scale:g} m per unit) -> {args.output}")
    return 0
