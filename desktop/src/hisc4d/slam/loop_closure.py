"""Loop verification: a Scan Context candidate becomes a loop edge only when point-to-plane ICP (Open3D) aligns the
query keyframe's cloud to the stacked clouds around its match, coarse to fine, with enough inliers at a small
residual."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from hisc4d.slam.scan_context import LoopCandidate
from hisc4d.slam.trajectory import invert, transform_points

reg = o3d.pipelines.registration


@dataclass(frozen=True)
class LoopParams:
    neighbours: int = 3            # keyframes either side of the match stacked as the target
    voxel_m: float = 0.25          # registration resolution
    stages_m: tuple = (2.0, 0.8, 0.3)  # max correspondence distance of each ICP stage
    iterations: int = 15           # per stage
    min_fitness: float = 0.6       # inlier fraction at the last stage
    max_rmse_m: float = 0.1        # inlier RMSE at the last stage
    query_gap: int = 3             # after a loop at keyframe q, the next is looked for from q + query_gap


@dataclass
class Loop:
    query: int
    match: int
    sc_distance: float
    fitness: float
    rmse_m: float
    match_T_query: np.ndarray  # level frame of the match <- level frame of the query
    information: np.ndarray    # 6x6
    accepted: bool


@dataclass
class RegistrationCloud:
    points: np.ndarray   # (N, 3) level frame, downsampled
    normals: np.ndarray  # (N, 3)


def registration_cloud(points: np.ndarray, voxel: float) -> RegistrationCloud:
    """Downsampled with normals, once per keyframe: every check that uses the keyframe shares it."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    pcd = pcd.voxel_down_sample(voxel)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=20))
    return RegistrationCloud(np.asarray(pcd.points), np.asarray(pcd.normals))


def to_o3d(cloud: RegistrationCloud, T: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    pts, nrm = cloud.points, cloud.normals
    if T is not None:
        pts, nrm = transform_points(T, pts), nrm @ T[:3, :3].T
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.normals = o3d.utility.Vector3dVector(nrm)
    return pcd


def stacked_target(clouds: list[RegistrationCloud], levels: np.ndarray, centre: int,
                   neighbours: int) -> o3d.geometry.PointCloud:
    """The clouds of keyframes centre +- neighbours, moved into the centre's level frame by the odometry."""
    lo, hi = max(0, centre - neighbours), min(len(clouds), centre + neighbours + 1)
    inv = invert(levels[centre])
    target = o3d.geometry.PointCloud()
    for k in range(lo, hi):
        target += to_o3d(clouds[k], inv @ levels[k])
    return target


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def verify(candidate: LoopCandidate, clouds: list[RegistrationCloud], levels: np.ndarray,
           p: LoopParams = LoopParams()) -> Loop:
    """ICP of the query keyframe (its own cloud) against the match's stacked neighbourhood, started from the
    Scan Context yaw with the two keyframes' origins together."""
    source = to_o3d(clouds[candidate.query])
    target = stacked_target(clouds, levels, candidate.match, p.neighbours)
    T = yaw_matrix(candidate.yaw_rad)
    result = None
    for dist in p.stages_m:
        result = reg.registration_icp(source, target, dist, T, reg.TransformationEstimationPointToPlane(),
                                      reg.ICPConvergenceCriteria(max_iteration=p.iterations))
        T = result.transformation
    info = reg.get_information_matrix_from_point_clouds(source, target, p.stages_m[-1], T)
    ok = result.fitness >= p.min_fitness and result.inlier_rmse <= p.max_rmse_m
    return Loop(candidate.query, candidate.match, candidate.distance, float(result.fitness),
                float(result.inlier_rmse), np.asarray(T), np.asarray(info), bool(ok))


def verify_all(candidates: list[LoopCandidate], clouds: list[RegistrationCloud], levels: np.ndarray,
               p: LoopParams = LoopParams(), progress=None) -> list[Loop]:
    """Verifies candidates in query order; the keyframes right after an accepted loop are skipped (their loops
    would say the same)."""
    loops, next_query = [], -1
    for c in sorted(candidates, key=lambda c: c.query):
        if c.query >= next_query:
            lp = verify(c, clouds, levels, p)
            loops.append(lp)
            if lp.accepted:
                next_query = c.query + p.query_gap
        if progress is not None:
            progress()
    return loops
