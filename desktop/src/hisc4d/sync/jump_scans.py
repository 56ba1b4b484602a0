"""The LiDAR's path through each sync jump from its own scans.

A front end's height through a jump (the sensor's fastest vertical motion, landings of many g) is centimetres off
where the sync stage needs millimetres: on the simulated 20 s gym hisc-odom's heights are 7-12 mm RMS off the truth
within 0.35 s of the apexes, and its clock 2.7 ms off. The wearer jumps in place, so every scan around a jump sees
the floor and walls of one still scan taken nearby: each is registered against it, point to plane, with its own
motion through the sweep as unknowns (a correction that changes linearly from the sweep's first column to its
last, on top of the trajectory's), so no deskew by the trajectory being corrected is needed. Only the shape of the
height around an apex matters to the sync (a constant offset cancels), so one reference serves a jump train.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from hisc4d.capture.trajectory import Trajectory
from hisc4d.slam.keyframes import KeyframeParams, deskewed_cloud, group, voxel_keys
from hisc4d.slam.scans import Scan, ScanReader, find_capture
from hisc4d.slam.trajectory import Trajectory as PoseTrajectory

@dataclass(frozen=True)
class JumpScanParams:
    half_window_s: float = 0.45        # scans this near an apex are registered (the alignment uses 0.3 + 0.04 s)
    reference_search_s: float = 3.0    # the reference: the stillest scan this near a jump, outside every window
    max_reference_speed_mps: float = 0.3  # a reference scan moving faster than this is no still scan
    correspondence_m: tuple[float, ...] = (0.15, 0.06)  # correspondence stages, coarse to fine
    iterations: int = 8
    source_voxel_m: float = 0.1        # the registered scan, thinned: the floor and walls need few points
    max_points: int = 4000
    target_voxel_m: float = 0.05
    normal_radius_m: float = 0.25
    min_fitness: float = 0.3           # a scan matching less of the reference keeps the trajectory's pose
    cloud: KeyframeParams = KeyframeParams(voxel_m=0.03)


@dataclass
class JumpScanResult:
    trajectory: Trajectory   # the input with the registered poses in place of the front end's
    registered: int          # scans re-registered
    kept: int                # scans in a window that kept the front end's pose (too little overlap)
    jumps_without_reference: int


def _speeds(traj: PoseTrajectory) -> np.ndarray:
    v = np.gradient(traj.positions, traj.times, axis=0)
    return np.linalg.norm(v, axis=1)


def _windows(times: np.ndarray, apexes: np.ndarray, half_window_s: float) -> np.ndarray:
    return np.any(np.abs(times[:, None] - apexes[None, :]) <= half_window_s, axis=1)


def _reference_for(apex: float, times: np.ndarray, speeds: np.ndarray, in_window: np.ndarray,
                   p: JumpScanParams) -> int | None:
    near = np.flatnonzero((np.abs(times - apex) <= p.reference_search_s) & ~in_window)
    if len(near) == 0:
        return None
    best = near[np.argmin(speeds[near])]
    return int(best) if speeds[best] <= p.max_reference_speed_mps else None


def _target(points: np.ndarray, p: JumpScanParams) -> tuple[cKDTree, np.ndarray, np.ndarray]:
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    pc = pc.voxel_down_sample(p.target_voxel_m)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=p.normal_radius_m, max_nn=20))
    q, n = np.asarray(pc.points), np.asarray(pc.normals)
    return cKDTree(q), q, n


def _timed_points(scan: Scan, p: JumpScanParams) -> tuple[np.ndarray, np.ndarray]:
    """The scan's returns (sensor frame) with their column times, one averaged return per voxel and column block."""
    xyz = scan.xyz
    w = xyz.shape[1]
    r2 = np.einsum("hwk,hwk->hw", xyz, xyz)
    mask = (r2 > p.cloud.blind_m ** 2) & (r2 < p.cloud.max_range_m ** 2) & np.isfinite(scan.column_times)[None, :]
    cols = np.nonzero(mask)[1]
    pts = np.asarray(xyz, np.float64)[mask]
    block = cols // p.cloud.deskew_block_columns
    keys = voxel_keys(pts, p.source_voxel_m) * (w // p.cloud.deskew_block_columns + 1) + block
    g = group(keys)
    means = g.sums(np.column_stack([pts, scan.column_times[cols]])) / g.counts[:, None]
    if len(means) > p.max_points:  # evenly through the sweep: the order is by voxel, the pick is seeded
        means = means[np.random.default_rng(0).choice(len(means), p.max_points, replace=False)]
    return means[:, :3], means[:, 3]


def _register(scan: Scan, along: PoseTrajectory, target, p: JumpScanParams) -> tuple[np.ndarray, float]:
    """world_T_sensor at the scan's end and the share of points matched. The sweep's motion is the trajectory's
    corrected by a small rigid motion that changes linearly over the sweep, from delta_start at its first column
    to delta_end at its last (12 unknowns): registered this way, a scan needs no deskew by a trajectory that is
    itself centimetres off through a jump. Gauss-Newton on point-to-plane distances with Tukey weights."""
    tree, q, normals = target
    pts, t = _timed_points(scan, p)
    t0, t1 = float(np.min(t)), float(np.max(t))
    alpha = (t - t0) / max(t1 - t0, 1e-9)
    base = along.at(t)
    world = np.einsum("nij,nj->ni", base[:, :3, :3], pts) + base[:, :3, 3]
    delta = np.zeros(12)
    matched = 0.0
    for distance in p.correspondence_m:
        for _ in range(p.iterations):
            d = (1 - alpha)[:, None] * delta[:6] + alpha[:, None] * delta[6:]
            moved = Rotation.from_rotvec(d[:, :3]).apply(world) + d[:, 3:]
            dist, j = tree.query(moved, distance_upper_bound=distance)
            ok = np.isfinite(dist)
            matched = float(ok.mean())
            if ok.sum() < 12:
                break
            n = normals[j[ok]]
            e = np.einsum("ij,ij->i", n, moved[ok] - q[j[ok]])
            weight = np.clip(1 - (e / distance) ** 2, 0, None) ** 2  # Tukey's biweight
            jr = np.hstack([np.cross(moved[ok], n), n])             # d e / d (rotation, translation), left
            a = alpha[ok][:, None]
            jac = np.hstack([(1 - a) * jr, a * jr])
            h = jac.T @ (weight[:, None] * jac) + 1e-6 * np.eye(12)
            step = -np.linalg.solve(h, jac.T @ (weight * e))
            delta += step
            if np.linalg.norm(step) < 1e-6:
                break
    end = along.at(scan.end_time)[0]
    correction = np.eye(4)
    correction[:3, :3] = Rotation.from_rotvec(delta[6:9]).as_matrix()
    correction[:3, 3] = delta[9:]
    return correction @ end, matched


def refine_jump_poses(capture_root, trajectory: Trajectory, apex_times_s,
                      p: JumpScanParams = JumpScanParams()) -> JumpScanResult:
    """`trajectory` (poses at scan ends, sensor clock) with the poses of the scans within `p.half_window_s` of each
    apex re-registered against a still scan near it. A jump without a still scan nearby keeps its poses."""
    poses = trajectory.matrices()
    traj = PoseTrajectory(trajectory.times_s, poses)
    times = traj.times
    apexes = np.sort(np.asarray(apex_times_s, np.float64))
    in_window = _windows(times, apexes, p.half_window_s)
    speeds = _speeds(traj)
    # Each window scan is registered against the reference of its nearest apex.
    references = {a: _reference_for(a, times, speeds, in_window, p) for a in apexes}
    window_idx = np.flatnonzero(in_window)
    nearest = apexes[np.argmin(np.abs(times[window_idx, None] - apexes[None, :]), axis=1)] if len(apexes) else []
    jobs = {int(i): references[a] for i, a in zip(window_idx, nearest) if references[a] is not None}
    wanted = sorted(set(jobs) | {r for r in jobs.values()})
    result = JumpScanResult(trajectory, 0, 0, sum(r is None for r in references.values()))
    if not jobs:
        return result

    reader = ScanReader(find_capture(capture_root))
    by_index = {}
    for scan in reader.read(times[wanted]):
        i = int(np.argmin(np.abs(times - scan.end_time)))
        if i in wanted:
            by_index[i] = scan
    targets = {r: _target(deskewed_cloud(by_index[r], traj, np.eye(4), p.cloud).points, p)
               for r in set(jobs.values()) if r in by_index}
    refined = poses.copy()
    for i, r in jobs.items():
        if i in by_index and r in targets:
            pose, matched = _register(by_index[i], traj, targets[r], p)
            if matched >= p.min_fitness:
                refined[i] = pose
                result.registered += 1
    result.kept = len(jobs) - result.registered
    result.trajectory = Trajectory(times, refined[:, :3, 3], Rotation.from_matrix(refined[:, :3, :3]).as_quat(),
                                   source=trajectory.source)
    return result
