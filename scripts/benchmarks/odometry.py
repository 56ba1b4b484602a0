"""The device odometry (build/bin/hisc-odom) against KISS-ICP on the same scans: ATE, RPE and time per scan.

Sequences: simulated head-mounted captures (60 s, with jumps, stairs and the second person; ground truth `gt.npz`
frame_world_T_lidar at each frame's last column) and the real 3-frame OS1-128 recording of ouster-sdk's test data
with its reference poses (KITTI). The simulated ones are `odom_{building,gym,campus}_60` under the sim cache, made
with `hisc4d sim --scene SCENE --duration 60 --seed 0 --no-pcap -o DIR` after the simulator's IMU fix (5ce747d):
captures made before it have an accelerometer ten times too large, which an IMU-driven filter cannot use.
Both methods run on one core (taskset / sched_setaffinity, KISS-ICP with one thread); their poses are compared at
the same instants (each scan's end). ATE: RMSE of the positions after the rigid (SE3, no scale) alignment that fits
them best; RPE: over 1 s (20 scans), the RMSE of the relative translation error in % of the distance travelled,
and of the relative rotation error in deg. The estimate's own path length is given beside the true one.
CPU time per scan is the registering thread's own CPU time (what one free core would take); wall time is what it
took on the shared machine.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.source import iter_decode, lcm_metadata
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.paths import REPO_ROOT, shared_data_dir

SIM_SEQUENCES = ("odom_building_60", "odom_gym_60", "odom_campus_60")
REAL_PCAP = "OS-1-128_v2.3.0_1024x10_lb_n3.pcap"
REAL_META = "OS-1-128_v2.3.0_1024x10.json"
REAL_POSES = "OS-1-128_v2.3.0_1024x10_lb_n3_poses_kitti.txt"
RPE_STEP = 20


def sim_cache() -> Path:
    """Simulated captures: $HISC_SIM_CACHE, else `../simcache` beside the checkout."""
    env = os.environ.get("HISC_SIM_CACHE")
    return Path(env) if env else REPO_ROOT.parent / "simcache"


# ---- metrics -------------------------------------------------------------------------------------------------

def align_rigid(est: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising |R est + t - ref| (Umeyama without scale)."""
    mu_e, mu_r = est.mean(0), ref.mean(0)
    u, _, vt = np.linalg.svd((ref - mu_r).T @ (est - mu_e))
    d = np.eye(3)
    d[2, 2] = np.sign(np.linalg.det(u @ vt))
    r = u @ d @ vt
    return r, mu_r - r @ mu_e


def metrics(est: np.ndarray, ref: np.ndarray) -> dict:
    """est, ref: (N, 4, 4) poses at the same instants."""
    r, t = align_rigid(est[:, :3, 3], ref[:, :3, 3])
    err = np.linalg.norm(est[:, :3, 3] @ r.T + t - ref[:, :3, 3], axis=1)
    length = float(np.linalg.norm(np.diff(ref[:, :3, 3], axis=0), axis=1).sum())
    # The estimate's own path length: a diverged run (a 2489 m path on a 76 m walk) cannot hide in the ATE.
    est_length = float(np.linalg.norm(np.diff(est[:, :3, 3], axis=0), axis=1).sum())
    out = {"poses": len(est), "length_m": length, "est_length_m": est_length,
           "ate_m": float(np.sqrt(np.mean(err ** 2))), "ate_max_m": float(err.max())}
    out["ate_percent"] = 100.0 * out["ate_m"] / length if length > 0 else float("nan")
    step = min(RPE_STEP, len(est) - 1)
    rel_e = np.linalg.inv(est[:-step]) @ est[step:]
    rel_r = np.linalg.inv(ref[:-step]) @ ref[step:]
    delta = np.linalg.inv(rel_r) @ rel_e
    dist = np.linalg.norm(rel_r[:, :3, 3], axis=1)
    moving = dist > 0.2
    trans = np.linalg.norm(delta[:, :3, 3], axis=1)
    rot = np.degrees(Rotation.from_matrix(delta[:, :3, :3]).magnitude())
    out["rpe_m"] = float(np.sqrt(np.mean(trans ** 2)))
    out["rpe_percent"] = float(100.0 * np.sqrt(np.mean((trans[moving] / dist[moving]) ** 2))) if moving.any() else 0.0
    out["rpe_deg"] = float(np.sqrt(np.mean(rot ** 2)))
    return out


def timing(cpu_ms: list[float], wall_ms: list[float]) -> dict:
    return {"cpu_ms_median": float(np.median(cpu_ms)), "cpu_ms_p99": float(np.percentile(cpu_ms, 99)),
            "wall_ms_median": float(np.median(wall_ms)), "wall_ms_p99": float(np.percentile(wall_ms, 99))}


def tum_poses(path: Path) -> tuple[np.ndarray, np.ndarray]:
    rows = np.atleast_2d(np.loadtxt(path))
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 4:8]).as_matrix()
    poses[:, :3, 3] = rows[:, 1:4]
    return rows[:, 0], poses


def at_times(times: np.ndarray, ref_times: np.ndarray, tol_s: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Indices (into times, into ref_times) of the instants both have."""
    j = np.clip(np.searchsorted(ref_times, times - tol_s), 0, len(ref_times) - 1)
    ok = np.abs(ref_times[j] - times) < tol_s
    return np.flatnonzero(ok), j[ok]


# ---- the two methods -----------------------------------------------------------------------------------------

def run_hisc(tool: Path, source: Path, out: Path, extra: list[str]) -> tuple[np.ndarray, np.ndarray, dict]:
    tum, per_scan = out / "hisc.tum", out / "hisc_scans.csv"
    cmd = ["taskset", "-c", "0", str(tool), str(source), "-o", str(tum), "--per-scan", str(per_scan), *extra]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    print(done.stdout.strip(), done.stderr.strip(), sep="\n", flush=True)
    with open(per_scan) as fh:
        rows = [r for r in csv.DictReader(fh) if r["state"] != "initializing"]
    t, poses = tum_poses(tum)
    out = timing([float(r["cpu_ms"]) for r in rows], [float(r["ms"]) for r in rows])
    out["diverged"] = "diverged" in done.stderr
    return t, poses, out


def decoded_scans(source: Path, meta: Path | None):
    """(end time s, points (N, 3), per-point times 0..1 within the scan) of every frame."""
    info = load_metadata(meta) if meta else lcm_metadata(source)
    lut = make_xyz_lut(info)
    w = info.columns_per_frame
    column_s = 1.0 / (w * info.fps)
    for item in iter_decode(source, info):
        if not isinstance(item, LidarFrame):
            continue
        valid = item.timestamp > 0
        if not valid.any():
            continue
        last = int(np.flatnonzero(valid)[-1])
        end_s = float(item.timestamp[last]) * 1e-9 + (w - 1 - last) * column_s
        xyz = cartesian(item.range, lut)
        keep = item.range > 0
        keep &= valid[None, :]
        col_t = (item.timestamp.astype(np.float64) * 1e-9 - end_s) / (w * column_s) + 1.0
        times = np.broadcast_to(col_t[None, :], item.range.shape)
        yield end_s, xyz[keep].astype(np.float64), times[keep].astype(np.float64)


def run_kiss(source: Path, meta: Path | None, voxel_m: float) -> tuple[np.ndarray, np.ndarray, dict]:
    from kiss_icp.config import load_config
    from kiss_icp.kiss_icp import KissICP

    config = load_config(None)
    config.data.min_range = 0.6  # the same near mask as hisc-odom
    config.mapping.voxel_size = voxel_m
    config.registration.max_num_threads = 1
    odom = KissICP(config)
    os.sched_setaffinity(0, {0})
    times, poses, cpu, wall = [], [], [], []
    for end_s, points, point_times in decoded_scans(source, meta):
        c0, w0 = time.thread_time(), time.perf_counter()
        odom.register_frame(points, point_times)
        cpu.append(1e3 * (time.thread_time() - c0))
        wall.append(1e3 * (time.perf_counter() - w0))
        times.append(end_s)
        poses.append(np.array(odom.last_pose))
    os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
    return np.array(times), np.array(poses), timing(cpu, wall)


# ---- sequences -----------------------------------------------------------------------------------------------

def sim_reference(capture: Path) -> tuple[np.ndarray, np.ndarray]:
    gt = np.load(capture / "gt.npz")
    times = gt["frame_column_times_s"][:, -1] + float(gt["sensor_clock_start_ns"]) * 1e-9
    return times, gt["frame_world_T_lidar"]


def evaluate(name: str, times, poses, ref_times, ref_poses, timing_: dict) -> dict:
    i, j = at_times(times, ref_times)
    out = {"sequence": name, **metrics(poses[i], ref_poses[j]), **timing_}
    return out


def real_reference(data: Path, times: np.ndarray) -> np.ndarray:
    rows = np.loadtxt(data / REAL_POSES)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    return poses


def memory_run(tool: Path, capture: Path, loops: int, work: Path) -> str:
    """hisc-odom replaying a capture `loops` times (its --loops): the map's size and the peak RSS per replay."""
    cmd = ["taskset", "-c", "0", str(tool), str(capture / "capture.lcm"), "-o", str(work / "loops.tum"),
           "--loops", str(loops)]
    done = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return done.stderr.strip() + "\n" + done.stdout.strip()


def table(results: list[dict]) -> str:
    head = ("| sequence | method | length m (estimated) | ATE m | ATE % | RPE % (1 s) | RPE deg (1 s) | "
            "CPU ms median / p99 | wall ms median / p99 |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in results:
        lines.append(f"| {r['sequence']} | {r['method']} | {r['length_m']:.1f} ({r['est_length_m']:.1f}) | "
                     f"{r['ate_m']:.3f} | "
                     f"{r['ate_percent']:.2f} | {r['rpe_percent']:.2f} | {r['rpe_deg']:.2f} | "
                     f"{r['cpu_ms_median']:.1f} / {r['cpu_ms_p99']:.1f} | "
                     f"{r['wall_ms_median']:.1f} / {r['wall_ms_p99']:.1f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sequences", nargs="*", default=list(SIM_SEQUENCES),
                    help="simulated captures: names under $HISC_SIM_CACHE or directories")
    ap.add_argument("--bin", type=Path, default=Path(os.environ.get("HISC_BIN", REPO_ROOT / "build" / "bin")))
    ap.add_argument("--kiss-voxel", type=float, default=0.5, help="KISS-ICP voxel size, m (its default: 1.0)")
    ap.add_argument("--no-kiss", action="store_true", help="only hisc-odom")
    ap.add_argument("--work", type=Path, default=Path("/tmp/hisc_bench_odometry"), help="scratch directory")
    ap.add_argument("--json", type=Path, help="write the results here too")
    ap.add_argument("--memory-loops", type=int, default=0,
                    help="also replay the first sequence this many times in one run (30: 30 min) for the memory bound")
    args = ap.parse_args()
    tool = args.bin / "hisc-odom"
    results = []
    print("load average at the start: %.2f %.2f %.2f" % os.getloadavg(), flush=True)
    for seq in args.sequences:
        capture = Path(seq) if Path(seq).is_dir() else sim_cache() / seq
        if not (capture / "capture.lcm").is_file():
            raise SystemExit(f"odometry bench: {capture}: no capture.lcm; make it with hisc4d sim --scene SCENE "
                             f"--duration 60 --seed 0 --no-pcap -o {capture}")
        name = capture.name
        work = args.work / name
        work.mkdir(parents=True, exist_ok=True)
        ref_t, ref_p = sim_reference(capture)
        t, p, tm = run_hisc(tool, capture / "capture.lcm", work, [])
        results.append({"method": "hisc-odom", **evaluate(name, t, p, ref_t, ref_p, tm)})
        print(table(results[-1:]).splitlines()[-1], flush=True)
        if not args.no_kiss:
            t, p, tm = run_kiss(capture / "capture.lcm", None, args.kiss_voxel)
            results.append({"method": "KISS-ICP", **evaluate(name, t, p, ref_t, ref_p, tm)})
            print(table(results[-1:]).splitlines()[-1], flush=True)
    data = shared_data_dir() / "ouster" / "pcaps"
    work = args.work / "real"
    work.mkdir(parents=True, exist_ok=True)
    methods = [("hisc-odom", lambda: run_hisc(tool, data / REAL_PCAP, work, ["--meta", str(data / REAL_META),
                                                                               "--no-body-mask"]))]
    if not args.no_kiss:
        methods.append(("KISS-ICP", lambda: run_kiss(data / REAL_PCAP, data / REAL_META, args.kiss_voxel)))
    for method, fn in methods:
        t, p, tm = fn()
        ref = real_reference(data, t)
        n = min(len(ref), len(p))
        # The reference poses are in the first frame's sensor frame: compare the motion since the first scan.
        rel = np.linalg.inv(p[0]) @ p[:n]
        results.append({"method": method, "sequence": "real OS1-128 (3 frames)", **metrics(rel, ref[:n]), **tm})
        print(table(results[-1:]).splitlines()[-1], flush=True)
    print("load average at the end: %.2f %.2f %.2f" % os.getloadavg())
    print(table(results))
    if args.memory_loops:
        first = Path(args.sequences[0]) if Path(args.sequences[0]).is_dir() else sim_cache() / args.sequences[0]
        print(memory_run(tool, first, args.memory_loops, args.work), flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
