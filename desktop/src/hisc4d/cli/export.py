"""`hisc4d export`: a refiner output folder's results in the formats others read (docs/optimize.md, Export)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import file_error


def add_parser(sub) -> None:
    p = sub.add_parser(
        "export",
        help="export OUT's results: SLOPER4D pickle, AMASS npz per person, scene mesh, points, TUM",
        description="Write OUT/export (or -d DEST): sloper4d.pkl (the published SLOPER4D keys), ROLE_METHOD_amass.npz "
        "(poses, trans, betas, world joints N x 24 x 3, LiDAR frame times) and ROLE_METHOD_pelvis.tum for each "
        "person's best result (ours, else Baseline 2), second_points.npz (the cropped points in W), "
        "lidar_trajectory.tum and scene_mesh.ply.",
    )
    p.add_argument("output", type=Path, help="the output folder of `hisc4d refine`")
    p.add_argument("-d", "--dest", type=Path, help="where to write (default OUT/export)")
    p.add_argument("--model", type=Path, help="SMPL model file (default: $HISC4D_BODY_MODEL, else the open model)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from hisc4d.body.layer import BodyModel
    from hisc4d.export.all import export_all

    if not args.output.is_dir():
        raise file_error(args.output, "no such output folder")
    for path in export_all(args.output, BodyModel.load(args.model), args.dest):
        print(path)
    return 0
