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
    p.add_argument("--ablation", action="store_true", help="also the table of loss-group ablations (paper Table "
                   "5) from OUT/ablation, which `hisc4d refine CAPTURE -o OUT --ablation` makes")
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


METHOD_ORDER = ("baseline1", "baseline2", "ours")
METHOD_LABEL = {"baseline1": "B1", "baseline2": "B2", "ours": "ours"}
# (key, label, scale to the printed unit): Table 3's metrics, then the ground-truth errors
TABLE_ROWS = (("cd_foot_m", "CD_foot (mm)", 1e3), ("fse_m", "FSE (mm)", 1e3), ("acc_mps2", "ACC (m/s^2)", 1.0),
              ("gle_m", "GLE (mm)", 1e3), ("l_coll_m", "L_coll (mm)", 1e3), ("cd_v2p_m", "CD_v2p (mm)", 1e3),
              ("mpjpe_m", "mpjpe, global (mm)", 1e3), ("per_vertex_m", "per-vertex (mm)", 1e3))


def _columns(persons: dict) -> list[tuple[str, str]]:
    cols = []
    for role in ("wearer", "second", *sorted(set(persons) - {"wearer", "second"})):
        methods = persons.get(role, {})
        cols += [(role, m) for m in (*METHOD_ORDER, *sorted(set(methods) - set(METHOD_ORDER))) if m in methods]
    return cols


def print_table(report: dict) -> None:
    """The paper's comparison table (Table 3): one row per metric, one column per person and method."""
    persons = report.get("persons", {})
    cols = _columns(persons)
    if not cols:
        return
    heads = [f"{role} {METHOD_LABEL.get(m, m)}" for role, m in cols]
    width = max(12, *(len(h) for h in heads))
    print("  " + f"{'metric':18s}" + "".join(f" {h:>{width}s}" for h in heads))
    print("  " + f"{'frames':18s}" + "".join(f" {persons[r][m]['frames']:>{width}d}" for r, m in cols))
    for key, label, scale in TABLE_ROWS:
        values = [persons[r][m].get(key) for r, m in cols]
        if all(v is None for v in values):
            continue
        cells = ["n/a" if v is None or math.isnan(v) else f"{v * scale:.{3 if scale == 1.0 else 1}f}" for v in values]
        print("  " + f"{label:18s}" + "".join(f" {c:>{width}s}" for c in cells))


# Table 5's metrics per person
ABLATION_METRICS = {"wearer": ("cd_foot_m", "acc_mps2", "l_coll_m", "gle_m", "mpjpe_m"),
                    "second": ("cd_foot_m", "acc_mps2", "l_coll_m", "cd_v2p_m", "mpjpe_m")}


def print_ablation(report: dict) -> None:
    """The paper's ablation table (Table 5): per person, one row per set of loss groups kept (all four is ours),
    one column per metric."""
    from hisc4d.optim.ablation import ABLATIONS, LOSS_GROUPS, ablation_name

    runs = report.get("ablation", {})
    if not runs:
        print(f"  no ablation results in {report['output']}/ablation (`hisc4d refine CAPTURE -o OUT --ablation` "
              "makes them)")
        return
    labels = {key: (label, scale) for key, label, scale in TABLE_ROWS}
    groups = tuple(LOSS_GROUPS)
    for role, keys in ABLATION_METRICS.items():
        rows = [(ablation_name(g), g, runs.get(role, {}).get(ablation_name(g))) for g in ABLATIONS]
        rows.append(("ours", groups, report.get("persons", {}).get(role, {}).get("ours")))
        keys = [k for k in keys if any(r and r.get(k) is not None for _, _, r in rows)]
        if not any(r for _, _, r in rows):
            continue
        print(f"  ablation, {role}:")
        print("  " + "".join(f" {g:>5s}" for g in groups) + "".join(f" {labels[k][0]:>18s}" for k in keys))
        for name, kept, r in rows:
            marks = "".join(f" {'x' if g in kept else '-':>5s}" for g in groups)
            cells = []
            for k in keys:
                v = None if r is None else r.get(k)
                scale = labels[k][1]
                cells.append("not run" if r is None else "n/a" if v is None or math.isnan(v) else
                             f"{v * scale:.{3 if scale == 1.0 else 1}f}")
            print("  " + marks + "".join(f" {c:>18s}" for c in cells))


def run(args: argparse.Namespace) -> int:
    from hisc4d.metrics.evaluate import evaluate

    report = evaluate(args.output, args.gt, args.model, progress=not args.no_progress, ablation=args.ablation)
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
    print_table(report)
    if args.ablation:
        print_ablation(report)
    if len(report) == 1:
        print("  nothing to evaluate yet (no sync.json, trajectory, map or persons/ results)")
    return 0
