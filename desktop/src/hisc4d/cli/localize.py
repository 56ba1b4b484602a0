"""`hisc4d localize`: the first person's Baseline 1 (IMU only) and Baseline 2 (IMU pose + LiDAR localisation, paper
eqs. 3-7) from the sync stage's outputs and the LiDAR trajectory; writes OUT/persons/wearer/baseline{1,2}.npz."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hisc4d.errors import HiscError, file_error


def add_parser(sub) -> None:
    p = sub.add_parser(
        "localize",
        help="place the wearer in W by the LiDAR trajectory (Baselines 1 and 2)",
        description="Convert the wearer's mocap (OUT/wearer_at_lidar.npz from `hisc4d sync`) to SMPL, place it in "
        "W by the calibration (Baseline 1) and by the head-mounted LiDAR's trajectory with the head-to-LiDAR "
        "offset from the start frames and the yaw of R_WI refined by Procrustes (Baseline 2). The trajectory: "
        "--trajectory, else OUT/traj_slam.txt (`hisc4d map`), else the one `hisc4d sync` used. OUT gets "
        "persons/wearer/baseline1.npz, baseline2.npz, localize.json and localize_top.png (docs/refine.md).",
    )
    p.add_argument("capture", type=Path, help="the capture folder (as given to `hisc4d sync`)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the output folder of `hisc4d sync`")
    p.add_argument("--trajectory", type=Path, help="LiDAR trajectory, TUM format, sensor-clock seconds")
    p.add_argument("--model", type=Path, help="SMPL model file (default: $HISC4D_BODY_MODEL, else the open model)")
    p.add_argument("--config", type=Path, help='JSON with a "localize" object overriding any setting')
    p.add_argument("--no-plot", action="store_true")
    p.set_defaults(run=run)


def load_config(path: Path | None):
    from dataclasses import fields

    from hisc4d.localize.pipeline import LocalizeConfig

    if path is None:
        return LocalizeConfig()
    if not path.is_file():
        raise file_error(path, "no such config file")
    try:
        doc = json.loads(path.read_text()).get("localize", {})
    except (json.JSONDecodeError, AttributeError) as exc:
        raise file_error(path, f"not a JSON object ({exc})") from None
    unknown = set(doc) - {f.name for f in fields(LocalizeConfig)}
    if unknown:
        raise HiscError(f"{path}: unknown localize setting(s) {', '.join(sorted(unknown))}")
    return LocalizeConfig(**doc)


def run(args: argparse.Namespace) -> int:
    from hisc4d.localize.imu_pose import rest_joints
    from hisc4d.localize.pipeline import localize, write_localisation
    from hisc4d.localize.plot import plot_top_view

    if not args.output.is_dir():
        raise file_error(args.output, "no such output folder (run `hisc4d sync CAPTURE -o OUT` first)")
    from hisc4d.sync.pipeline import read_sync

    synced = Path(read_sync(args.output).get("capture", ""))
    if synced.resolve() != args.capture.resolve():
        print(f"warning: {args.output} was synchronised from {synced}, not {args.capture}")
    loc = localize(args.output, args.trajectory, load_config(args.config), args.model)
    write_localisation(loc, args.output)
    if not args.no_plot:
        from hisc4d.body.layer import BodyModel

        pelvis_rest = rest_joints(BodyModel.load(args.model), loc.betas)[0]
        plot_top_view(loc.baseline1, loc.baseline2, loc.lidar_positions, loc.valid, pelvis_rest,
                      args.output / "localize_top.png")
    r = loc.report
    for w in r["warnings"]:
        print(f"warning: {w}")
    print(f"{args.capture}: {r['valid_frames']} of {r['frames']} LiDAR frames, trajectory {r['trajectory']}")
    print(f"t_hl (LiDAR in the head frame) {[round(v, 3) for v in r['head_to_lidar_m']]} m from "
          f"{r['head_to_lidar_source']}; yaw of R_WI refined by {r['yaw_refinement_deg']:+.2f} deg; "
          f"IMU pelvis {r['pelvis_gap_m']['end']:.3f} m from the LiDAR's at the end")
    print(f"-> {args.output}/persons/wearer/baseline1.npz, baseline2.npz")
    return 0
