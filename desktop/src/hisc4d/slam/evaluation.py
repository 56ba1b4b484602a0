"""Errors of a SLAM result against the simulator's ground truth (tests and benchmarks only: a method never reads
gt.npz or scene.ply)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from hisc4d.slam.trajectory import Trajectory, invert, transform_points

NS = 1e-9


def ground_truth_trajectory(gt_path: str | Path) -> Trajectory:
    """The true sensor pose at every frame's last column, timed on the sensor clock (as the decoder's)."""
    gt = np.load(gt_path)
    t0 = float(gt["sensor_clock_start_ns"]) * NS
    return Trajectory(gt["frame_column_times_s"][:, -1] + t0, gt["frame_world_T_lidar"].astype(np.float64))


def drifted_trajectory(gt: Trajectory, seed: int = 0, yaw_deg_per_m: float = 0.05, scale_error: float = 0.01,
                       tilt_deg_per_m: float = 0.005, noise_m: float = 0.002) -> Trajectory:
    """A STAND-IN FRONT END for tests and benchmarks: the true trajectory corrupted by odometry-like drift (a yaw
    drift and a tilt drift growing with the distance walked, a scale error, position jitter), expressed in the
    first scan's frame as an odometry's world is."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    steps = np.diff(gt.positions, axis=0)
    dist = np.linalg.norm(steps, axis=1)
    yaw = np.r_[0.0, np.cumsum(np.radians(yaw_deg_per_m) * dist * (1 + 0.3 * rng.standard_normal(len(dist))))]
    tilt = np.r_[np.zeros((1, 2)), np.cumsum(np.radians(tilt_deg_per_m) * dist[:, None] * rng.choice([-1, 1], 2),
                                             axis=0)]
    drift = Rotation.from_euler("zxy", np.column_stack([yaw, tilt])).as_matrix()
    pos = np.vstack([gt.positions[:1], gt.positions[0] + np.cumsum(
        np.einsum("nij,nj->ni", drift[1:], steps) * (1 + scale_error), axis=0)])
    pos += rng.normal(0, noise_m, pos.shape)
    poses = gt.poses.copy()
    poses[:, :3, :3] = drift @ gt.poses[:, :3, :3]
    poses[:, :3, 3] = pos
    return Trajectory(gt.times.copy(), invert(poses[0]) @ poses)


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The rigid transform (4x4) that best maps points src onto dst (least squares, no scale)."""
    cs, cd = src.mean(0), dst.mean(0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = cd - r @ cs
    return out


def matched(est: Trajectory, gt: Trajectory, max_dt: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """Indices (est, gt) of poses at the same instant."""
    j = np.clip(np.searchsorted(gt.times, est.times), 1, len(gt) - 1)
    j = np.where(np.abs(gt.times[j - 1] - est.times) < np.abs(gt.times[j] - est.times), j - 1, j)
    ok = np.abs(gt.times[j] - est.times) <= max_dt
    return np.flatnonzero(ok), j[ok]


@dataclass
class TrajectoryErrors:
    ate_rmse_m: float          # after the best rigid alignment of all positions
    start_to_end_m: float      # end position error with both trajectories aligned at their first pose
    gt_T_est: np.ndarray       # the best rigid alignment


def trajectory_errors(est: Trajectory, gt: Trajectory) -> TrajectoryErrors:
    i, j = matched(est, gt)
    if len(i) < 3:
        raise ValueError("fewer than 3 poses of the estimate match ground-truth times")
    align = kabsch(est.positions[i], gt.positions[j])
    res = transform_points(align, est.positions[i]) - gt.positions[j]
    first = gt.poses[j[0]] @ invert(est.poses[i[0]])
    end = transform_points(first, est.positions[i[-1]][None])[0] - gt.positions[j[-1]]
    return TrajectoryErrors(float(np.sqrt((res ** 2).sum(1).mean())), float(np.linalg.norm(end)), align)


@dataclass
class MapErrors:
    map_to_scene_m: float      # mean distance of map points to the true scene surface (the paper's CD error)
    scene_to_map_m: float      # mean distance of the scanned part of the true surface to the map
    chamfer_m: float           # the mean of the two
    over_10cm: float           # fraction of map points farther than 10 cm from the scene


def map_errors(map_points: np.ndarray, scene_ply: str | Path, observed_points: np.ndarray,
               voxel: float = 0.05, on_scene_m: float = 0.1) -> MapErrors:
    """Chamfer distance between a map (already in the scene's frame) and the true scene mesh. The scene side is
    the surface the sensor scanned: `observed_points` (the same scans placed by the true poses) moved onto their
    closest scene points, one a voxel, those farther than `on_scene_m` (people) left out."""
    from hisc4d.slam.keyframes import voxel_mean

    mesh = o3d.io.read_triangle_mesh(str(scene_ply))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    d_map = scene.compute_distance(o3d.core.Tensor(map_points.astype(np.float32))).numpy()
    obs = voxel_mean(observed_points.astype(np.float64), voxel)[0].astype(np.float32)
    closest = scene.compute_closest_points(o3d.core.Tensor(obs))["points"].numpy().astype(np.float64)
    reference = closest[np.linalg.norm(closest - obs, axis=1) < on_scene_m]
    d_scene, _ = cKDTree(map_points).query(reference)
    a, b = float(d_map.mean()), float(d_scene.mean())
    return MapErrors(a, b, 0.5 * (a + b), float((d_map > 0.1).mean()))


def score(capture: str | Path, out: str | Path) -> dict:
    """Errors of the SLAM result in OUT against CAPTURE's ground truth (trajectory before/after, map)."""
    from hisc4d.slam.keyframes import level_frame
    from hisc4d.slam.pipeline import load_keyframes
    from hisc4d.slam.trajectory import read_tum

    capture, out = Path(capture), Path(out)
    gt = ground_truth_trajectory(capture / "gt.npz")
    keys = load_keyframes(out)
    before = trajectory_errors(read_tum(out / "traj_odom.txt").transformed(keys.levelling), gt)
    after = trajectory_errors(read_tum(out / "traj_slam.txt"), gt)
    seen = np.vstack([transform_points(level_frame(g), c.points.astype(np.float64))
                      for g, c in zip(gt.at(keys.times), keys.clouds)])
    map_pts = np.asarray(o3d.io.read_point_cloud(str(out / "map.ply")).points)
    m = map_errors(transform_points(after.gt_T_est, map_pts), capture / "scene.ply", seen)
    return {"ate_before_m": before.ate_rmse_m, "ate_after_m": after.ate_rmse_m,
            "start_to_end_before_m": before.start_to_end_m, "start_to_end_after_m": after.start_to_end_m,
            "map_to_scene_m": m.map_to_scene_m, "scene_to_map_m": m.scene_to_map_m, "chamfer_m": m.chamfer_m,
            "map_over_10cm": m.over_10cm}


def main(argv: list[str] | None = None) -> int:
    """`python -m hisc4d.slam.evaluation stand-in CAPTURE ODOM.txt` writes the drifted-truth stand-in front end;
    `python -m hisc4d.slam.evaluation score CAPTURE OUT` prints the errors of `hisc4d map CAPTURE -o OUT`."""
    import argparse
    import json

    from hisc4d.slam.trajectory import write_tum

    parser = argparse.ArgumentParser(prog="python -m hisc4d.slam.evaluation", description=main.__doc__)
    sub = parser.add_subparsers(dest="what", required=True)
    s = sub.add_parser("stand-in", help="write the drifted true trajectory (a test front end)")
    s.add_argument("capture", type=Path)
    s.add_argument("output", type=Path)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--exact", action="store_true", help="no drift: the true trajectory")
    c = sub.add_parser("score", help="errors of a SLAM output folder against the ground truth")
    c.add_argument("capture", type=Path)
    c.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    if args.what == "stand-in":
        gt = ground_truth_trajectory(args.capture / "gt.npz")
        traj = gt.transformed(invert(gt.poses[0])) if args.exact else drifted_trajectory(gt, args.seed)
        write_tum(args.output, traj, "stand-in front end: " + ("true" if args.exact else "drifted true") +
                  " trajectory in the first scan's frame")
    else:
        print(json.dumps({k: round(v, 4) for k, v in score(args.capture, args.out).items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
