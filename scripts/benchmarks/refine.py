"""Refiner part 1 on simulated captures (docs/refine.md, docs/benchmarks.md): sync error, SLAM back-end time and map
Chamfer distance, and the first person's GLE with Baseline 2.

Per capture, in one output folder: `hisc4d sync` on the simulator's LiDAR poses (as the tests do), `hisc4d map`
with the stand-in front end (the true trajectory with odometry-like drift, `python -m hisc4d.slam.evaluation
stand-in`) and, with --exact, once more on the true poses alone, then `hisc4d localize` on the map's trajectory
and `hisc4d eval --gt`, and `hisc4d localize` once more on the true poses. Only this benchmark reads the truth. Times are the map process's CPU seconds (user +
system, all its threads) and wall seconds; the machine's load average is printed with them.

    .venv/bin/python scripts/benchmarks/refine.py [--capture DIR ...] [--exact] [--work DIR]

Default captures: the 40 s building walk back to its start that the map test uses (hisc4d.sim.cache).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hisc4d.capture import Trajectory, write_tum
from hisc4d.slam.evaluation import ground_truth_trajectory, score

HISC4D = [sys.executable, "-m", "hisc4d.cli.main"]


def run(cmd: list[str]) -> tuple[float, float, str]:
    """(CPU s, wall s, stdout) of one command."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, done.stdout


def true_tum(capture: Path, path: Path) -> Path:
    from scipy.spatial.transform import Rotation

    gt = ground_truth_trajectory(capture / "gt.npz")
    write_tum(Trajectory(gt.times, gt.poses[:, :3, 3], Rotation.from_matrix(gt.poses[:, :3, :3]).as_quat(),
                         source="gt"), path)
    return path


def bench(capture: Path, work: Path, exact: bool) -> dict:
    out = work / capture.name
    out.mkdir(parents=True, exist_ok=True)
    duration = float(np.ptp(ground_truth_trajectory(capture / "gt.npz").times))
    row: dict = {"capture": str(capture), "duration_s": round(duration, 1)}
    run(HISC4D + ["sync", str(capture), "-o", str(out), "--trajectory", str(true_tum(capture, out / "gt.tum")),
                  "--no-progress", "--no-plot"])
    stand_in = out / "stand_in.txt"
    run([sys.executable, "-m", "hisc4d.slam.evaluation", "stand-in", str(capture), str(stand_in)])
    load = os.getloadavg()
    cpu, wall, _ = run(HISC4D + ["map", str(capture), "-o", str(out), "--odom", str(stand_in), "--force",
                                 "--no-progress"])
    timing = json.loads((out / "timing.json").read_text())
    row.update(map_cpu_s=round(cpu, 1), map_wall_s=round(wall, 1), load_average=[round(x, 1) for x in load],
               stage_cpu_s={k[:-4]: v for k, v in timing.items() if k.endswith("_cpu")},
               realtime_factor_cpu=round(duration / cpu, 2),
               realtime_factor_cpu_without_mesh=round(duration / (cpu - timing.get("mesh_cpu", 0.0)), 2))
    row["map_stand_in"] = score(capture, out)
    run(HISC4D + ["localize", str(capture), "-o", str(out), "--no-plot"])
    _, _, report = run(HISC4D + ["eval", str(out), "--gt", str(capture), "--json", "--no-progress"])
    doc = json.loads(report)
    row["sync_error_ms"] = {k: round(v * 1e3, 3) for k, v in doc["sync_error_s"].items()}
    from hisc4d.localize.evaluation import wearer_errors

    def wearer() -> dict:
        return {m: {k: round(v, 4) for k, v in e.items() if isinstance(v, float)}
                for m, e in wearer_errors(out, capture).items()}

    row["wearer_on_map_trajectory"] = wearer()
    run(HISC4D + ["localize", str(capture), "-o", str(out), "--no-plot", "--trajectory", str(out / "gt.tum")])
    row["wearer_on_true_trajectory"] = wearer()
    if exact:
        exact_out = work / f"{capture.name}_exact"
        exact_odom = exact_out / "true.txt"
        exact_out.mkdir(parents=True, exist_ok=True)
        run([sys.executable, "-m", "hisc4d.slam.evaluation", "stand-in", str(capture), str(exact_odom), "--exact"])
        run(HISC4D + ["map", str(capture), "-o", str(exact_out), "--odom", str(exact_odom), "--force",
                      "--no-progress"])
        row["map_true_poses"] = score(capture, exact_out)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--capture", type=Path, action="append", help="a simulated capture (repeatable)")
    parser.add_argument("--exact", action="store_true", help="also map the true poses (the map's own error)")
    parser.add_argument("--work", type=Path, help="keep the outputs here (default: a temporary folder)")
    args = parser.parse_args()
    captures = args.capture
    if not captures:
        from hisc4d.sim.cache import simulated_capture

        captures = [simulated_capture("building", 40.0, 0)]
    with tempfile.TemporaryDirectory(prefix="hisc-bench-refine-") as tmp:
        work = args.work or Path(tmp)
        for capture in captures:
            print(json.dumps(bench(capture, work, args.exact)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
