"""The full three-stage optimization of both people over 7,725 frames (the paper's S4) on a synthetic problem, or
(`--from-output OUT`) on a `hisc4d refine` output folder's inputs, in CPU and wall seconds, extrapolated to --frames.

The problem is `hisc4d.optim.synthetic.make_problem`: the simulator's two walkers on a flat floor, the wearer's
LiDAR on its head, the second person's points ray cast from it, inertial-suit errors on the initial motion. The
open body model (13,348 vertices). Both people are optimized side by side (--people-at-once, one torch thread
each by default). Prints the time of each part with the load average, the peak resident memory, and the mean
per-vertex error against the truth before and after.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import tempfile
import time

import torch

from hisc4d.body.layer import BodyModel
from hisc4d.optim.config import load_config
from hisc4d.optim.driver import build_scene_field, default_device, optimize
from hisc4d.optim.synthetic import make_problem, vertex_error


def peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20


def from_output(args, body, config, device) -> None:
    """Both people of a refiner output folder side by side, in process CPU seconds (the machine is shared: its wall
    clock says less) and wall seconds, the 7,725-frame figure extrapolated from the per-frame cost."""
    from pathlib import Path

    import numpy as np

    from hisc4d.optim.from_output import person_inputs, read_scene
    from hisc4d.slam.trajectory import Trajectory as Poses
    from hisc4d.capture.trajectory import read_tum

    out = Path(args.from_output)
    traj = read_tum(out / "lidar_trajectory.tum")
    times = np.load(out / "wearer_at_lidar.npz")["lidar_time_s"]
    people, _, _ = person_inputs(out, Poses(traj.times_s, traj.matrices()).at(times))
    if args.frames_limit:
        from dataclasses import replace
        cut = lambda a: None if a is None else a[: args.frames_limit]
        people = [replace(p, pose=p.pose[: args.frames_limit], trans=p.trans[: args.frames_limit],
                          imu_body_pose=cut(p.imu_body_pose), lidar_T=cut(p.lidar_T), points=cut(p.points),
                          viewer_T=cut(p.viewer_T)) for p in people]
    scene = read_scene(out)
    c0, t0 = time.process_time(), time.perf_counter()
    field = build_scene_field(scene, people, config, device)
    c_field, w_field = time.process_time() - c0, time.perf_counter() - t0
    print(f"scene field: {field.fine_blocks} fine blocks, {c_field:.1f} CPU s, {w_field:.1f} wall s")
    frames = sum(len(p.pose) for p in people) / len(people)
    with tempfile.TemporaryDirectory() as tmp:
        c0, t0 = time.process_time(), time.perf_counter()
        optimize(people, scene, config, out_dir=tmp, body=body, device=device, field=field, progress=False,
                 people_at_once=args.people_at_once)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    load = os.getloadavg()
    print(f"  both people, {frames:.0f} frames each, {args.people_at_once} at once, {torch.get_num_threads()} torch "
          f"threads: {cpu:.1f} CPU s, {wall:.1f} wall s ({1e3 * cpu / frames:.1f} CPU ms, {1e3 * wall / frames:.1f} "
          f"wall ms a frame of both), load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}", flush=True)
    scale = args.frames / frames
    windows = math.ceil((args.frames - config.fixed_boundary_frames) / (config.window - config.fixed_boundary_frames))
    print(f"extrapolated to {args.frames} frames of both people ({windows} windows each; linear in frames, the field "
          f"scaled too): {(cpu + c_field) * scale:.0f} CPU s = {(cpu + c_field) * scale / 60:.1f} CPU min, "
          f"{(wall + w_field) * scale / 60:.1f} wall min at this load (goal <= 15 min); device {device}")
    print(f"  peak resident memory: {peak_rss_gib():.2f} GiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=7725)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1: the two people run side by side)")
    ap.add_argument("--people-at-once", type=int, default=2, help="people optimized side by side in threads")
    ap.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default=None, help="settings JSON (default: the package's)")
    ap.add_argument("--from-output", metavar="OUT", help="time the windows of a `hisc4d refine` output folder's "
                    "inputs and extrapolate to --frames")
    ap.add_argument("--frames-limit", type=int, default=0, help="with --from-output: only the first N frames")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device) if args.device else default_device()
    body = BodyModel.load()
    config = load_config(args.config)
    if args.from_output:
        from_output(args, body, config, device)
        return

    t0 = time.perf_counter()
    problem = make_problem(args.frames / args.rate, seed=args.seed, rate_hz=args.rate, body=body, config=config)
    n = len(problem.people[0].pose)
    t_problem = time.perf_counter() - t0
    print(f"synthetic problem: {n} frames at {args.rate:g} Hz, made in {t_problem:.0f} s", flush=True)

    t0 = time.perf_counter()
    field = build_scene_field(problem.scene, problem.people, config, device)
    t_field = time.perf_counter() - t0
    print(f"scene field: {field.fine_blocks} fine blocks, {t_field:.1f} s", flush=True)

    with tempfile.TemporaryDirectory() as out:
        c0, t0 = time.process_time(), time.perf_counter()
        results = optimize(problem.people, problem.scene, config, out_dir=out, body=body, device=device, field=field,
                           people_at_once=args.people_at_once)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    total = t_field + wall
    print(f"\nfull three-stage optimization, iterations {config.iterations}, windows of {config.window}, "
          f"device {device}, {args.threads} torch threads, {args.people_at_once} people at once:")
    for person in problem.people:
        truth = problem.truth[person.name]
        before = vertex_error(body, person.betas, person.pose, person.trans, truth, every=10)
        after = vertex_error(body, person.betas, results[person.name].pose, results[person.name].trans, truth,
                             every=10)
        print(f"  {person.name:7s} per-vertex error {before * 1e3:5.1f} -> {after * 1e3:5.1f} mm")
    load = os.getloadavg()
    print(f"  both people: {wall:.1f} wall s, {cpu:.1f} CPU s; load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    print(f"  total (field + both people): {total:.1f} s = {total / 60:.1f} min (goal <= 15 min)")
    print(f"  peak resident memory: {peak_rss_gib():.2f} GiB")


if __name__ == "__main__":
    main()
