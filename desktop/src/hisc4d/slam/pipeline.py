"""`hisc4d map`: odometry -> keyframes -> Scan Context loops -> pose graph -> map -> mesh, each stage cached in the
output folder so that a rerun (or the next stage of the refiner) starts from what is there.

OUT/traj_odom.txt   the front end's trajectory (TUM, sensor clock, pose at scan end): the device's live odometry
                    when the log holds a usable one, else hisc-odom's (timing.json's "front_end" says which)
OUT/keyframes.npz   keyframe times, frame ids, odometry and optimised level frames, levelling, descriptors
OUT/keyframe_clouds.npz  their deskewed clouds (level frames), the map's source
OUT/loops.json      every verified candidate (accepted or not) with its ICP fitness and RMSE, and whether the
                    pose graph's consistency test kept it
OUT/pose_graph.json the drift model and gate the pose graph used
OUT/traj_slam.txt   the trajectory after loop closure (TUM, gravity-levelled world)
OUT/map.ply         the global map with normals;  OUT/scene_mesh.ply  its Poisson surface
OUT/trajectory_top.png  top view before/after loop closure;  OUT/timing.json  seconds per stage
"""

from __future__ import annotations

import json
import resource
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import open3d as o3d
from tqdm import tqdm

from hisc4d.errors import HiscError
from hisc4d.slam import keyframes as kf
from hisc4d.slam.loop_closure import (Loop, LoopParams, RegistrationCloud, refine_loops, registration_cloud,
                                      verify_all)
from hisc4d.slam.mapping import GlobalMap, MapParams, build_map, keyframe_beams, read_map, scene_mesh, write_map
from hisc4d.capture.device_log import log_files
from hisc4d.io.ouster.source import is_lcm_log
from hisc4d.slam.device_odometry import device_front_end
from hisc4d.slam.odometry import run_odometry
from hisc4d.slam.plots import plot_top_view
from hisc4d.slam.consistency import HISC_ODOM_DRIFT, UNKNOWN_DRIFT, FrontEndDrift, GateParams
from hisc4d.slam.pose_graph import corrected_trajectory, odometry_edges, optimise
from hisc4d.slam.scan_context import ScanContextParams, descriptor, loop_candidates
from hisc4d.slam.scans import ScanDecoder, ScanReader, find_capture, read_imu, sensor_info
from hisc4d.slam.trajectory import Trajectory, read_tum, write_tum
from hisc4d.slam.workers import Pool, default_workers, start_server, worker_cpu_seconds


@dataclass(frozen=True)
class SlamParams:
    keyframes: kf.KeyframeParams = field(default_factory=kf.KeyframeParams)
    scan_context: ScanContextParams = field(default_factory=ScanContextParams)
    loops: LoopParams = field(default_factory=LoopParams)
    map: MapParams = field(default_factory=MapParams)
    mesh: bool = True
    refine_edges: bool = False  # ICP-refined keyframe edges: off, they made the trajectory worse in a test
    drift: FrontEndDrift | None = None  # the front end's; None: hisc-odom's, or UNKNOWN_DRIFT for --odom's file
    gate: GateParams = field(default_factory=GateParams)


@dataclass
class Keyframes:
    times: np.ndarray        # (K,) s
    frame_ids: np.ndarray    # (K,)
    levels: np.ndarray       # (K, 4, 4) world_T_level from the (levelled) odometry
    descriptors: np.ndarray  # (K, rings, sectors)
    levelling: np.ndarray    # 4x4 applied to the odometry's world
    tilt_deg: float
    clouds: list[kf.KeyframeCloud]
    optimised: np.ndarray | None = None


@dataclass
class SlamResult:
    out: Path
    odom: Trajectory
    slam: Trajectory
    keyframes: Keyframes
    loops: list[Loop]
    map: GlobalMap
    timing: dict


def save_keyframes(out: Path, k: Keyframes) -> None:
    extra = {} if k.optimised is None else {"optimised_levels": k.optimised}
    np.savez(out / "keyframes.npz", times=k.times, frame_ids=k.frame_ids, levels=k.levels,
             descriptors=k.descriptors, levelling=k.levelling, tilt_deg=k.tilt_deg, **extra)
    sizes = np.array([len(c.points) for c in k.clouds])
    np.savez(out / "keyframe_clouds.npz", sizes=sizes,
             points=np.vstack([c.points for c in k.clouds]) if k.clouds else np.zeros((0, 3), np.float32),
             views=np.vstack([c.views for c in k.clouds]) if k.clouds else np.zeros((0, 3), np.float32))


def load_keyframes(out: Path) -> Keyframes:
    a = np.load(out / "keyframes.npz")
    with np.load(out / "keyframe_clouds.npz") as c:  # each c[key] reads the whole array again: once each
        sizes, points, views = c["sizes"], c["points"], c["views"]
    bounds = np.r_[0, np.cumsum(sizes)]
    clouds = [kf.KeyframeCloud(points[s:e], views[s:e]) for s, e in zip(bounds[:-1], bounds[1:])]
    return Keyframes(a["times"], a["frame_ids"], a["levels"], a["descriptors"], a["levelling"],
                     float(a["tilt_deg"]), clouds, a["optimised_levels"] if "optimised_levels" in a else None)


def loops_to_json(loops: list[Loop]) -> list[dict]:
    return [{"query": lp.query, "match": lp.match, "scan_context_distance": lp.sc_distance,
             "fitness": lp.fitness, "rmse_m": lp.rmse_m, "accepted": lp.accepted,
             "match_T_query": lp.match_T_query.tolist(), "information": lp.information.tolist(),
             "in_graph": lp.in_graph, "odometry_chi2": lp.odometry_chi2} for lp in loops]


def loops_from_json(items: list[dict]) -> list[Loop]:
    return [Loop(d["query"], d["match"], d["scan_context_distance"], d["fitness"], d["rmse_m"],
                 np.array(d["match_T_query"]), np.array(d["information"]), d["accepted"], d.get("in_graph"),
                 d.get("odometry_chi2")) for d in items]


def front_end_drift(p: SlamParams, front_end: str) -> FrontEndDrift:
    """The drift model of the pose graph's odometry edges: the one asked for, else by which front end ran."""
    if p.drift is not None:
        return p.drift
    return UNKNOWN_DRIFT if front_end.startswith("the trajectory given") else HISC_ODOM_DRIFT


def make_keyframes(capture: Path, odom: Trajectory, p: SlamParams, progress: bool, workers: int = 1
                   ) -> tuple[Keyframes, list[RegistrationCloud]]:
    """The keyframes and their registration clouds; with `workers` > 1 each keyframe's scan is decoded and
    processed in a worker process while this one reads the capture on."""
    files = find_capture(capture)
    reader = ScanReader(files)
    imu = read_imu(capture, files, reader.info)
    levelling, tilt = kf.gravity_levelling(odom, imu, kf.sensor_T_imu(reader.info))
    level_odom = odom.transformed(levelling)
    ready = kf.deskew_ready(level_odom.times, 1.0 / reader.info.fps)
    chosen = kf.select_keyframes(level_odom, p.keyframes.distance_m, p.keyframes.angle_deg, ready)
    wanted = level_odom.times[chosen]
    items = []
    with tqdm(total=len(wanted), desc="keyframes", unit="kf", disable=not progress or None, leave=False) as bar, \
            Pool(workers, _keyframe_job, (reader.decoder, wanted, level_odom, p)) as pool:
        for item in pool.map_ordered(reader.read_packets(wanted)):
            if item is not None:
                items.append(item)
            bar.update()
    if reader.damage:
        print(f"hisc4d: warning: {reader.damage}")
    if len(items) < 2:
        raise HiscError(f"{files.name}: only {len(items)} of the {len(wanted)} keyframe scans of the trajectory "
                        "were found in the capture (is the trajectory from this capture?)")
    items.sort(key=lambda it: it[0])
    times, ids, levels, descs, clouds, regs = zip(*items)
    return Keyframes(np.array(times), np.array(ids), np.stack(levels), np.stack(descs), levelling, tilt,
                     list(clouds)), list(regs)


def _keyframe_job(decoder: ScanDecoder, wanted: np.ndarray, level_odom: Trajectory, p: SlamParams):
    """One keyframe from its frame's packets: (time, frame id, level frame, descriptor, cloud, registration
    cloud), or None for a frame without returns."""
    def job(item):
        fid, packets = item
        scan = decoder(fid, packets)
        if scan is None:
            return None
        i = int(np.argmin(np.abs(wanted - scan.end_time)))
        level = kf.level_frame(level_odom.at(wanted[i])[0])
        cloud = kf.deskewed_cloud(scan, level_odom, level, p.keyframes)
        return (wanted[i], scan.frame_id, level, descriptor(cloud.points.astype(np.float64), p.scan_context),
                cloud, registration_cloud(cloud.points, p.loops.voxel_m))
    return job


def _registration_job(voxel_m: float):
    return lambda cloud: registration_cloud(cloud.points, voxel_m)


def session_logs(capture: Path) -> list[Path]:
    """The LCM logs of a capture (a session folder's in recording order, or the log itself)."""
    if capture.is_dir():
        return log_files(capture)
    return [capture] if capture.is_file() and is_lcm_log(capture) else []


def front_end(capture: Path, odom_path: Path, odom_tum: Path | None, odom_bin: Path | None,
              rerun_odometry: bool) -> str:
    """Writes OUT/traj_odom.txt: --odom's file, else the device's live odometry when the log holds a usable one
    (hisc4d.slam.device_odometry), else hisc-odom's run. Returns which, in words."""
    if odom_tum is not None:
        shutil.copyfile(odom_tum, odom_path)
        return f"the trajectory given ({odom_tum})"
    files = find_capture(capture)
    logs = session_logs(capture)
    why = "--rerun-odometry" if rerun_odometry else "the capture has no LCM log"
    if logs and not rerun_odometry:
        front = device_front_end(logs, sensor_info(files), odom_path)
        if front.trajectory is not None:
            return f"device odometry: the ODOMETRY channel of the log ({front.note})"
        why = front.note
    run_odometry(capture, files, odom_path, odom_bin)
    return f"hisc-odom (run here: {why})"


def run_slam(capture: str | Path, out: str | Path, odom_tum: str | Path | None = None,
             odom_bin: str | Path | None = None, params: SlamParams = SlamParams(), force: bool = False,
             progress: bool = True, workers: int | None = None, rerun_odometry: bool = False) -> SlamResult:
    """`workers`: processes for the keyframes and loop checks (default: the CPUs, at most 4; 1 = serial)."""
    capture, out = Path(capture), Path(out)
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise HiscError(f"map: {workers} workers (at least 1)")

    if workers > 1:
        start_server()

    def pool_of(setup, args):
        return Pool(workers, setup, args)
    out.mkdir(parents=True, exist_ok=True)
    timing_path = out / "timing.json"
    timing = {} if force or not timing_path.is_file() else json.loads(timing_path.read_text())

    def fresh(*names: str) -> bool:
        return force or not all((out / n).is_file() for n in names)

    def cpu_now() -> float:
        """This process's CPU seconds, its workers' and its finished children's (hisc-odom)."""
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + worker_cpu_seconds() + children.ru_utime + children.ru_stime

    cpu = {"t": cpu_now()}
    worker_cpu_start = worker_cpu_seconds()

    def timed(name: str, t0: float) -> None:
        """Wall seconds of the stage, and CPU seconds of this process and its workers (steadier on a shared
        machine)."""
        now = cpu_now()
        timing[name] = round(time.perf_counter() - t0, 3)
        timing[name + "_cpu"] = round(now - cpu["t"], 3)
        cpu["t"] = now
        timing_path.write_text(json.dumps(timing, indent=1))

    odom_path = out / "traj_odom.txt"
    if odom_tum is not None and not Path(odom_tum).is_file():
        raise HiscError(f"{odom_tum}: no such trajectory file (--odom)")
    if fresh("traj_odom.txt"):
        for stale in ("odometry", "odometry_cpu", "front_end"):
            timing.pop(stale, None)
        t0 = time.perf_counter()
        cpu["t"] = cpu_now()
        if odom_tum is not None:
            read_tum(odom_tum)  # a bad file is named before anything is written
        timing["front_end"] = front_end(capture, odom_path, odom_tum, odom_bin, rerun_odometry)
        timed("odometry", t0)
        force = True  # every later stage depends on it
    odom = read_tum(odom_path)
    timing["workers"] = workers

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()
    reg_clouds = None
    if fresh("keyframes.npz", "keyframe_clouds.npz"):
        keys, reg_clouds = make_keyframes(capture, odom, params, progress, workers)
        save_keyframes(out, keys)
        timed("keyframes", t0)
        force = True
    else:
        keys = load_keyframes(out)

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()

    def registration_clouds():
        nonlocal reg_clouds
        if reg_clouds is None:
            with pool_of(_registration_job, (params.loops.voxel_m,)) as pool:
                reg_clouds = list(pool.map_ordered(keys.clouds))
        return reg_clouds

    if fresh("loops.json"):
        candidates = loop_candidates(keys.descriptors, keys.times, params.scan_context, keys.levels[:, :3, 3])
        with tqdm(total=len(candidates), desc="loop checks", unit="pair", disable=not progress or None,
                  leave=False) as bar:
            loops = verify_all(candidates, registration_clouds(), keys.levels, params.loops, bar.update,
                               pool_of if workers > 1 else None)
        loops = refine_loops(loops, lambda k: keys.clouds[k].points, keys.levels, params.loops)
        (out / "loops.json").write_text(json.dumps(loops_to_json(loops)))
        timed("loops", t0)
        force = True
    else:
        loops = loops_from_json(json.loads((out / "loops.json").read_text()))

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()
    level_odom = odom.transformed(keys.levelling)
    graph_path = out / "pose_graph.json"
    graph_setup = {"drift": asdict(front_end_drift(params, timing.get("front_end", ""))),
                   "gate": asdict(params.gate), "refine_edges": params.refine_edges}
    same_setup = graph_path.is_file() and json.loads(graph_path.read_text()) == graph_setup
    if fresh("traj_slam.txt") or keys.optimised is None or not same_setup:
        with tqdm(total=len(keys.times) - 1, desc="keyframe edges", unit="edge",
                  disable=not progress or not params.refine_edges or None, leave=False) as bar:
            edges = odometry_edges(keys.levels, registration_clouds() if params.refine_edges else None,
                                   progress=bar.update)
        graph = optimise(keys.levels, edges, loops, FrontEndDrift(**graph_setup["drift"]), params.gate)
        keys.optimised = graph.poses
        for lp, kept, d2 in zip(loops, graph.in_graph, graph.odometry_chi2):
            lp.in_graph, lp.odometry_chi2 = kept, None if np.isnan(d2) else round(d2, 3)
        (out / "loops.json").write_text(json.dumps(loops_to_json(loops)))
        graph_path.write_text(json.dumps(graph_setup, indent=1))
        slam = corrected_trajectory(level_odom, keys.times, keys.levels, keys.optimised)
        write_tum(out / "traj_slam.txt", slam, "hisc4d map: after loop closure, gravity-levelled world")
        save_keyframes(out, keys)
        timed("pose_graph", t0)
        force = True
    else:
        slam = read_tum(out / "traj_slam.txt")

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()
    if fresh("map.ply"):
        beams = keyframe_beams(sensor_info(find_capture(capture)), level_odom.at(keys.times))
        gmap = build_map(keys.clouds, keys.optimised, params.map, beams)
        write_map(out / "map.ply", gmap)
        timed("map", t0)
        force = True
    else:
        gmap = read_map(out / "map.ply")

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()
    if params.mesh and fresh("scene_mesh.ply"):
        mesh = scene_mesh(gmap, params.map)
        o3d.io.write_triangle_mesh(str(out / "scene_mesh.ply"), mesh)
        timed("mesh", t0)

    t0 = time.perf_counter()
    cpu["t"] = cpu_now()
    plot_top_view(out / "trajectory_top.png", level_odom, slam, keys.optimised[:, :3, 3], loops,
                  capture.name, gmap.points)
    timed("plot", t0)
    timing["worker_cpu"] = round(worker_cpu_seconds() - worker_cpu_start, 3)  # in the stages' _cpu already
    timing_path.write_text(json.dumps(timing, indent=1))
    return SlamResult(out, odom, slam, keys, loops, gmap, timing)


def summary(r: SlamResult) -> str:
    accepted = sum(lp.accepted for lp in r.loops)
    kept = sum(bool(lp.in_graph) for lp in r.loops)
    return (f"front end: {r.timing.get('front_end', 'unknown (an older run)')}\n"
            f"{len(r.odom)} poses, {len(r.keyframes.times)} keyframes (levelled by {r.keyframes.tilt_deg:.1f} deg), "
            f"{kept} loops in the pose graph ({accepted} verified by ICP) of {len(r.loops)} candidates, "
            f"map {len(r.map.points):,} points -> {r.out}")


def params_dict(p: SlamParams) -> dict:
    return asdict(p)
