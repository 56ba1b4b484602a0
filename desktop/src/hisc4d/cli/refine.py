"""`hisc4d refine`: the whole desktop refiner on one capture, every stage cached in OUT (docs/optimize.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hisc4d.errors import HiscError, file_error


def add_parser(sub) -> None:
    p = sub.add_parser(
        "refine",
        help="the whole refiner: map, sync, localisation, second-person tracking, optimization, export",
        description="Run every stage of the desktop refiner on CAPTURE: SLAM (hisc-odom, or --trajectory) with the "
        "map and scene mesh, calibration and sync, the wearer's Baselines 1 and 2, the second person's tracking "
        "and Baselines 1 and 2, the three-stage scene-aware optimization of both people (ours) and the export. "
        "Each stage is skipped when OUT holds its files; the optimization resumes from its last finished window. "
        "Ends with a summary and the metrics table (docs/optimize.md).",
    )
    p.add_argument("capture", type=Path, help="the capture folder")
    p.add_argument("-o", "--output", type=Path, required=True, help="the output folder")
    p.add_argument("--trajectory", type=Path, help="TUM LiDAR trajectory (sensor clock, pose at scan end) to use "
                   "instead of running hisc-odom")
    p.add_argument("--odom-bin", type=Path, help="the hisc-odom executable (default: $HISC_ODOM, build/bin)")
    p.add_argument("--config", type=Path, help="optimizer settings JSON (default: hisc4d/optim/default_weights.json)")
    p.add_argument("--device", choices=["cpu", "cuda"], help="torch device (default: cuda when available)")
    p.add_argument("--model", type=Path, help="SMPL model file (default: $HISC4D_BODY_MODEL, else the open model)")
    p.add_argument("--threads", type=int, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--ablation", action="store_true", help="also the loss-group ablation (paper Table 5): four more "
                   "optimizations into OUT/ablation, printed by `hisc4d eval OUT --ablation`")
    p.add_argument("--no-export", action="store_true", help="skip OUT/export")
    p.add_argument("--no-eval", action="store_true", help="end without the metrics table")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import torch

    from hisc4d.cli.eval import print_ablation, print_table
    from hisc4d.metrics.evaluate import evaluate
    from hisc4d.optim.pipeline import RefineOptions, refine

    if args.trajectory is not None and not args.trajectory.is_file():
        raise file_error(args.trajectory, "no such trajectory file (--trajectory)")
    if args.config is not None and not args.config.is_file():
        raise file_error(args.config, "no such settings file (--config)")
    if args.device == "cuda" and not torch.cuda.is_available():
        raise HiscError("refine: --device cuda, but torch sees no CUDA device")
    if args.threads is not None:
        if args.threads < 1:
            raise HiscError("refine: --threads must be at least 1")
        torch.set_num_threads(args.threads)
    opts = RefineOptions(args.trajectory, args.odom_bin, args.config, args.device, args.model,
                         export=not args.no_export, ablation=args.ablation, progress=not args.no_progress)
    summary = refine(args.capture, args.output, opts)
    print(f"\n{args.capture} -> {args.output}")
    for name, t in summary["stages"].items():
        print(f"  {name:9s} {t['wall_s']:8.1f} s wall, {t['cpu_s']:8.1f} s CPU")
    for name, n in summary.get("frames", {}).items():
        losses = ", ".join(f"{k} {v:.4g}" for k, v in sorted(summary["final_losses"][name].items()))
        print(f"  {name}: {n} frames optimized; last window's weighted terms: {losses}")
    if not args.no_eval:
        report = evaluate(args.output, model=args.model, progress=not args.no_progress, ablation=args.ablation)
        print_table(report)
        if args.ablation:
            print_ablation(report)
    return 0
