"""Loop verification: a Scan Context candidate becomes a loop edge only when point-to-plane ICP (Open3D) aligns the
query keyframe's cloud to the stacked clouds around its match, coarse to fine, with enough inliers at a small
residual.

Cost: each Open3D ICP call builds a k-d tree of its target, which is most of a check's time; so there are two
stages, and the information matrix comes from the last stage's correspondences instead of another tree.
(Thinning the stacked target again would be cheaper but changes what the inlier RMSE threshold means: the
residual is a point-to-point distance, larger on a sparser target.)"""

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
    stages_m: tuple = (1.0, 0.3)   # max correspondence distance of each ICP stage
    iterations: int = 10           # per stage
    min_fitness: float = 0.6       # inlier fraction at the last stage
    max_rmse_m: float = 0.1        # inlier RMSE at the last stage
    query_gap: int = 3             # after a loop at keyframe q, the next is looked for from q + query_gap
    # a loop may differ from the odometry's relative pose by this much plus so much per metre walked between
    max_offset_m: float = 3.0
    offset_per_m: float = 0.05
    max_yaw_offset_deg: float = 15.0
    yaw_offset_per_m_deg: float = 0.2
    # an accepted loop is refined on finer clouds: on 25 cm voxels ICP can stop in a hall half a metre off
    fine_voxel_m: float = 0.1
    fine_stages_m: tuple = (0.2, 0.1)
    fine_iterations: int = 20
    fine_min_fitness: float = 0.5  # below it the coarse result stands


@dataclass
class Loop:
    query: int
    match: int
    sc_distance: float
    fitness: float
    rmse_m: float
    match_T_query: np.ndarray  # level frame of the match <- level frame of the query
    information: np.ndarray    # 6x6
    accepted: bool             # by ICP
    in_graph: bool | None = None        # kept by the pose graph's consistency test (None: not yet tested)
    odometry_chi2: float | None = None  # its squared Mahalanobis distance to the odometry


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


def information_matrix(target: o3d.geometry.PointCloud, correspondences: np.ndarray) -> np.ndarray:
    """Open3D's point-cloud information matrix (as get_information_matrix_from_point_clouds) from the
    correspondences an ICP already found: sum over matched target points q of G^T G, G = [[q]x^T | I]."""
    q = np.asarray(target.points)[np.asarray(correspondences, np.int64).reshape(-1, 2)[:, 1]]
    g = np.zeros((len(q), 3, 6))
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    g[:, 0, 1], g[:, 0, 2] = z, -y
    g[:, 1, 0], g[:, 1, 2] = -z, x
    g[:, 2, 0], g[:, 2, 1] = y, -x
    g[:, 0, 3] = g[:, 1, 4] = g[:, 2, 5] = 1.0
    return np.einsum("nki,nkj->ij", g, g)


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    return out


def yaw_deg(T: np.ndarray) -> float:
    return float(np.degrees(np.arctan2(T[1, 0], T[0, 0])))


def icp_coarse_to_fine(source, target, T: np.ndarray, stages_m: tuple, iterations: int):
    """Point-to-plane ICP coarse to fine: one stage per max correspondence distance."""
    result = None
    for dist in stages_m:
        result = reg.registration_icp(source, target, dist, T, reg.TransformationEstimationPointToPlane(),
                                      reg.ICPConvergenceCriteria(max_iteration=iterations))
        T = result.transformation
    return result, np.asarray(T)


def verify(candidate: LoopCandidate, clouds: list[RegistrationCloud], levels: np.ndarray,
           p: LoopParams = LoopParams(), path_m: float = 0.0) -> Loop:
    """ICP of the query keyframe (its own cloud) against the match's stacked neighbourhood, started from the
    odometry's relative pose, and when that fails from the Scan Context yaw with the two keyframes' origins
    together. Accepted with enough inliers at a small residual, and only where the result differs from the
    odometry by what its drift over the `path_m` walked between the two could explain: a corridor looks the same
    turned round, and a 180 degree alignment there fits as well as the true one."""
    source = to_o3d(clouds[candidate.query])
    target = stacked_target(clouds, levels, candidate.match, p.neighbours)
    odometry = invert(levels[candidate.match]) @ levels[candidate.query]
    max_offset = p.max_offset_m + p.offset_per_m * path_m
    max_yaw = p.max_yaw_offset_deg + p.yaw_offset_per_m_deg * path_m
    best = None
    for start in (odometry, yaw_matrix(candidate.yaw_rad)):
        result, T = icp_coarse_to_fine(source, target, start, p.stages_m, p.iterations)
        off = invert(odometry) @ T
        near = np.linalg.norm(off[:3, 3]) <= max_offset and abs(yaw_deg(off)) <= max_yaw
        ok = result.fitness >= p.min_fitness and result.inlier_rmse <= p.max_rmse_m and near
        if best is None or (ok, result.fitness) > (best[0], best[1].fitness):
            best = (ok, result, T)
        if ok:
            break
    ok, result, T = best
    info = information_matrix(target, np.asarray(result.correspondence_set))
    return Loop(candidate.query, candidate.match, candidate.distance, float(result.fitness),
                float(result.inlier_rmse), T, info, bool(ok))


def refine_loops(loops: list[Loop], points_of, levels: np.ndarray, p: LoopParams = LoopParams()) -> list[Loop]:
    """Each accepted loop's ICP again on `fine_voxel_m` clouds (made here from `points_of(k)`, keyframe k's level
    frame points, only for the keyframes the accepted loops read), from its coarse result; its pose, residual and
    information become the fine stage's when enough points still match."""
    fine: dict[int, RegistrationCloud] = {}

    def cloud(k: int) -> RegistrationCloud:
        if k not in fine:
            fine[k] = registration_cloud(points_of(k), p.fine_voxel_m)
        return fine[k]

    out = []
    for lp in loops:
        if not lp.accepted:
            out.append(lp)
            continue
        lo, hi = max(0, lp.match - p.neighbours), min(len(levels), lp.match + p.neighbours + 1)
        clouds = {k: cloud(k) for k in (lp.query, *range(lo, hi))}
        target = stacked_target([clouds.get(k) for k in range(len(levels))], levels, lp.match, p.neighbours)
        result, T = icp_coarse_to_fine(to_o3d(clouds[lp.query]), target, lp.match_T_query, p.fine_stages_m,
                                       p.fine_iterations)
        if result.fitness < p.fine_min_fitness:
            out.append(lp)
            continue
        out.append(Loop(lp.query, lp.match, lp.sc_distance, float(result.fitness), float(result.inlier_rmse), T,
                        information_matrix(target, np.asarray(result.correspondence_set)), True))
    return out


def verify_all(candidates: list[LoopCandidate], clouds: list[RegistrationCloud], levels: np.ndarray,
               p: LoopParams = LoopParams(), progress=None, pool_of=None) -> list[Loop]:
    """Verifies candidates in query order; the keyframes right after an accepted loop are skipped (their loops
    would say the same). `pool_of(setup, args)` (hisc4d.slam.workers) checks them on several cores: every
    candidate is checked there and the skipped ones' results dropped, the same loops as one by one."""
    path = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(levels[:, :3, 3], axis=0), axis=1))]
    ordered = sorted(candidates, key=lambda c: c.query)
    if pool_of is None or len(ordered) < 4:  # a pool of workers costs about as much as 3 checks
        return _in_order(ordered, lambda n, c: verify(c, clouds, levels, p, float(path[c.query] - path[c.match])),
                         p, progress)
    with pool_of(_loop_job, (levels, p)) as pool:
        results = pool.map_ordered(_loop_item(c, clouds, levels, p, path) for c in ordered)
        done: list[Loop] = []

        def result_of(n: int, c: LoopCandidate) -> Loop:
            while len(done) <= n:
                done.append(next(results))
            return done[n]

        return _in_order(ordered, result_of, p, progress)  # checks still queued are cancelled on the way out


def _in_order(ordered: list[LoopCandidate], result_of, p: LoopParams, progress) -> list[Loop]:
    """The skip rule over the candidates in query order; `result_of(n, candidate)` checks one."""
    loops, next_query = [], -1
    for n, c in enumerate(ordered):
        if c.query >= next_query:
            lp = result_of(n, c)
            loops.append(lp)
            if lp.accepted:
                next_query = c.query + p.query_gap
        if progress is not None:
            progress()
    return loops


def _loop_item(c: LoopCandidate, clouds: list[RegistrationCloud], levels: np.ndarray, p: LoopParams,
               path: np.ndarray) -> tuple:
    """A check's job: only the clouds it reads travel to the worker (the rest are None)."""
    needed = {c.query, *range(max(0, c.match - p.neighbours), min(len(clouds), c.match + p.neighbours + 1))}
    return c, [clouds[k] if k in needed else None for k in range(len(clouds))], float(path[c.query] - path[c.match])


def _loop_job(levels: np.ndarray, p: LoopParams):
    def job(item) -> Loop:
        c, clouds, path_m = item
        return verify(c, clouds, levels, p, path_m)
    return job
