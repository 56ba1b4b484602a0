"""`hisc4d eval`: every metric the results in an output folder allow (docs/refine.md), with a simulated capture's
ground truth when one is given."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser(
        "eval",
        help="metrics of the results in an output folder (paper Sec. 5.2; ground-truth errors with --gt)",
        description="Print the metrics OUT's results allow: per person and method (OUT/persons/ROLE/METHOD.npz) "
        "CD_foot, FSE, ACC, GLE (wearer), L_coll and CD_v2p (second, with its LiDAR points); with --gt a simulated "
        "capture's sync error, gravity error, ATE of OUT/lidar_trajectory.tum, global MPJPE and per-vertex error, "
        "and the map's distance to the true scene. Lengths in mm, ACC in m/s^2.",
    )
    p.add_argument("output", type=Path, help="the output folder of the refiner's stages")
    p.add_argument("--gt", type=Path, metavar="CAPTURE", help="a simulated capture whose gt.npz to compare with")
    p.add_argument("--model", type=Path, help="SMPL model file or folder (default: $HISC4D_BODY_MODEL or the open one)")
    p.add_argument("--json", action="store_true", help="print the report as JSON (SI units)")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def _fmt(key: str, value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if key.endswith("_s"):
        return f"{value * 1e3:.3f} ms"
    if key.endswith("_m"):
        return f"{value * 1e3:.1f} mm"
    if key.endswith("_mps2"):
        return f"{value:.3f} m/s^2"
    if key.endswith("_deg"):
        return f"{value:.3f} deg"
    return str(value)


def run(args: argparse.Namespace) -> int:
    from hisc4d.metrics.evaluate import evaluate

    report = evaluate(args.output, args.gt, args.model, progress=not args.no_progress)
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print(f"{args.output}:")
    for role, err in report.get("sync_error_s", {}).items():
        print(f"  sync error {role}: {_fmt('_s', err)}")
    for key, value in report.get("calib", {}).items():
        print(f"  calib {key}: {_fmt(key, value)}")
    for key in ("ate_m", "map_to_scene_m"):
        if key in report:
            print(f"  {key[:-2]}: {_fmt(key, report[key])}")
    if "scene" in report:
        print(f"  scene for CD_foot and L_coll: {report['scene']}")
    for role, methods in report.get("persons", {}).items():
        for method, metrics in methods.items():
            items = ", ".join(f"{k[:-2] if k.endswith('_m') else k.rsplit('_', 1)[0] if '_' in k else k} "
                              f"{_fmt(k, v)}" for k, v in metrics.items() if k != "frames")
            print(f"  {role} {method} ({metrics['frames']} frames): {items}")
    if len(report) == 1:
        print("  nothing to evaluate yet (no sync.json, trajectory, map or persons/ results)")
    return 0
