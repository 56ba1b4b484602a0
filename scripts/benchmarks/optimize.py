"""The full three-stage optimization of both people over 7,725 frames (the paper's S4) on a synthetic problem.

The problem is `hisc4d.optim.synthetic.make_problem`: the simulator's two walkers on a flat floor, the wearer's
LiDAR on its head, the second person's points ray cast from it, inertial-suit errors on the initial motion. The
open body model (13,348 vertices). Prints the time of each part, the peak resident memory, and the mean per-vertex
error against the truth before and after.
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=7725)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--config", default=None, help="settings JSON (default: the package's)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device) if args.device else default_device()
    body = BodyModel.load()
    config = load_config(args.config)

    t0 = time.perf_counter()
    problem = make_problem(args.frames / args.rate, seed=args.seed, rate_hz=args.rate, body=body, config=config)
    n = len(problem.people[0].pose)
    t_problem = time.perf_counter() - t0
    print(f"synthetic problem: {n} frames at {args.rate:g} Hz, made in {t_problem:.0f} s", flush=True)

    t0 = time.perf_counter()
    field = build_scene_field(problem.scene, problem.people, config, device)
    t_field = time.perf_counter() - t0
    print(f"scene field: {field.fine_blocks} fine blocks, {t_field:.1f} s", flush=True)

    times, results = {}, {}
    with tempfile.TemporaryDirectory() as out:
        for person in problem.people:
            t0 = time.perf_counter()
            results.update(optimize([person], problem.scene, config, out_dir=out, body=body, device=device,
                                    field=field))
            times[person.name] = time.perf_counter() - t0
    total = t_field + sum(times.values())
    print(f"\nfull three-stage optimization, iterations {config.iterations}, windows of {config.window}, "
          f"device {device}, {args.threads} CPU threads:")
    for person in problem.people:
        truth = problem.truth[person.name]
        before = vertex_error(body, person.betas, person.pose, person.trans, truth, every=10)
        after = vertex_error(body, person.betas, results[person.name].pose, results[person.name].trans, truth,
                             every=10)
        print(f"  {person.name:7s} {times[person.name]:7.1f} s   per-vertex error {before * 1e3:5.1f} -> "
              f"{after * 1e3:5.1f} mm")
    print(f"  total (field + both people): {total:.1f} s = {total / 60:.1f} min (goal <= 15 min)")
    print(f"  peak resident memory: {peak_rss_gib():.2f} GiB")


if __name__ == "__main__":
    main()
