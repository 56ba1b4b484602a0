"""The whole refiner on one capture (`hisc4d refine`): map, calibration and sync, the wearer's localisation, the
second person's tracking, the three-stage optimization and the export, each stage cached in OUT and skipped when
its files are there (the optimization resumes from its last finished window).

The map stage runs in OUT/map in the trajectory's own world; its mesh, map and trajectory are then carried into W
(OUT/scene_mesh.ply, map.ply, lidar_trajectory.tum) once the calibration has placed the first scan.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial.transform import Rotation

from hisc4d.capture import trajectory as tum
from hisc4d.errors import HiscError
from hisc4d.slam.trajectory import Trajectory as PoseTrajectory

MAP_DIR = "map"
SUMMARY_FILE = "refine.json"


@dataclass
class RefineOptions:
    trajectory: Path | None = None   # a TUM trajectory to use instead of running hisc-odom
    odom_bin: Path | None = None
    optim_config: Path | None = None
    device: str | None = None        # cpu, cuda, or None: cuda when available
    model: Path | None = None
    export: bool = True
    ablation: bool = False           # also the loss-group ablation (hisc4d.optim.ablation)
    progress: bool = True
    timing: dict = field(default_factory=dict)


def _timed(opts: RefineOptions, name: str, t0: float, c0: float) -> None:
    opts.timing[name] = {"wall_s": round(time.perf_counter() - t0, 2), "cpu_s": round(time.process_time() - c0, 2)}


def _stage(opts: RefineOptions, name: str) -> tuple[float, float]:
    if opts.progress:
        print(f"== {name}", flush=True)
    return time.perf_counter(), time.process_time()


def map_to_world(out: Path, traj: tum.Trajectory, world_T_lidar0: np.ndarray) -> np.ndarray:
    """OUT/map's mesh, map and trajectory carried into W; returns world_T_traj."""
    poses = traj.matrices()
    w_T_traj = world_T_lidar0 @ np.linalg.inv(poses[0])
    m = out / MAP_DIR
    mesh = o3d.io.read_triangle_mesh(str(m / "scene_mesh.ply"))
    mesh.transform(w_T_traj)
    o3d.io.write_triangle_mesh(str(out / "scene_mesh.ply"), mesh)
    cloud = o3d.io.read_point_cloud(str(m / "map.ply"))
    cloud.transform(w_T_traj)
    o3d.io.write_point_cloud(str(out / "map.ply"), cloud)
    w = w_T_traj[None] @ poses
    tum.write_tum(tum.Trajectory(traj.times_s, w[:, :3, 3], Rotation.from_matrix(w[:, :3, :3]).as_quat(),
                                 source="W"), out / "lidar_trajectory.tum")
    return w_T_traj


def refine(capture_dir: Path, out: Path, opts: RefineOptions = RefineOptions()) -> dict:
    import torch

    from hisc4d.body.layer import BodyModel
    from hisc4d.calib.calibrate import CalibConfig, calibrate, read_calibration, write_calibration
    from hisc4d.capture.folder import open_capture
    from hisc4d.localize.pipeline import localize, write_localisation
    from hisc4d.metrics.results import PERSONS_DIR
    from hisc4d.optim.config import load_config
    from hisc4d.optim.driver import optimize
    from hisc4d.optim.from_output import CHECKPOINTS_DIR, person_inputs, read_scene, save_ours
    from hisc4d.slam.pipeline import run_slam
    from hisc4d.sync.pipeline import SyncConfig, sync_capture, write_sync
    from hisc4d.track.pipeline import track_second_person, write_tracking

    capture_dir, out = Path(capture_dir), Path(out)
    if not capture_dir.is_dir():
        raise HiscError(f"{capture_dir}: no such capture folder")
    out.mkdir(parents=True, exist_ok=True)
    summary = {"capture": str(capture_dir), "stages": opts.timing}
    config = load_config(opts.optim_config)  # a bad settings file stops the run before any work

    t0, c0 = _stage(opts, "map (odometry, loop closure, map, mesh)")
    run_slam(capture_dir, out / MAP_DIR, odom_tum=opts.trajectory, odom_bin=opts.odom_bin, progress=opts.progress)
    traj_file = out / MAP_DIR / "traj_slam.txt"
    traj = tum.read_tum(traj_file)
    _timed(opts, "map", t0, c0)

    capture = open_capture(capture_dir, progress=opts.progress)
    if not (out / "sync.json").is_file() or not (out / "calib.json").is_file():
        t0, c0 = _stage(opts, "calibration and sync")
        cal_cfg = CalibConfig()
        write_calibration(calibrate(capture, cal_cfg), out, cal_cfg)
        result = sync_capture(capture, traj, SyncConfig())
        result.warnings = capture.warnings + result.warnings
        write_sync(result, capture, out)
        _timed(opts, "sync", t0, c0)
    calib = read_calibration(out)
    w_T_traj = map_to_world(out, traj, np.array(calib["world_T_lidar0"]))

    if not (out / PERSONS_DIR / "wearer" / "baseline2.npz").is_file():
        t0, c0 = _stage(opts, "localisation of the wearer")
        write_localisation(localize(out, traj_file, model=opts.model), out)
        _timed(opts, "localize", t0, c0)

    body = BodyModel.load(opts.model)
    if not (out / PERSONS_DIR / "second" / "baseline2.npz").is_file() and "second" in capture.performers:
        t0, c0 = _stage(opts, "tracking of the second person")
        map_points = np.asarray(o3d.io.read_point_cloud(str(out / MAP_DIR / "map.ply")).points)
        tr = track_second_person(capture, out, PoseTrajectory(traj.times_s, traj.matrices()), map_points,
                                 body=body, progress=opts.progress)
        write_tracking(tr, out)
        _timed(opts, "track", t0, c0)

    t0, c0 = _stage(opts, "optimization (3 stages, windows)")
    times = np.load(out / "wearer_at_lidar.npz")["lidar_time_s"]
    world_T_lidar = PoseTrajectory(traj.times_s, traj.matrices()).transformed(w_T_traj).at(times)
    people, initial, spans = person_inputs(out, world_T_lidar)
    device = torch.device(opts.device) if opts.device else None
    results = optimize(people, read_scene(out), config, out_dir=out / CHECKPOINTS_DIR, body=body, device=device,
                       progress=opts.progress)
    save_ours(out, initial, spans, results)
    summary["final_losses"] = {name: r.losses[-1][-1] for name, r in results.items()}
    summary["frames"] = {p.name: len(p.pose) for p in people}
    _timed(opts, "optimize", t0, c0)

    if opts.ablation:
        from hisc4d.optim.ablation import run_ablations

        t0, c0 = _stage(opts, "ablation (4 more optimizations)")
        run_ablations(out, world_T_lidar, config, body, device, opts.progress)
        _timed(opts, "ablation", t0, c0)

    if opts.export:
        from hisc4d.export.all import export_all

        t0, c0 = _stage(opts, "export")
        summary["export"] = [str(p) for p in export_all(out, body)]
        _timed(opts, "export", t0, c0)
    (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=1))
    return summary
