"""Pose graph of the keyframes' level frames: odometry edges between neighbours weighted by the front end's drift
model, and the verified loops that agree with the odometry and with each other (hisc4d.slam.consistency), solved
by Open3D's Levenberg-Marquardt global optimisation; the first keyframe is held fixed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from hisc4d.slam.consistency import (FrontEndDrift, GateParams, HISC_ODOM_DRIFT, OdometryChain, consistent_loops,
                                     edge_covariance, loop_covariance)
from hisc4d.slam.loop_closure import Loop, RegistrationCloud, icp_coarse_to_fine, to_o3d
from hisc4d.slam.trajectory import Trajectory, interpolate_poses, invert

reg = o3d.pipelines.registration


@dataclass
class OdometryEdge:
    source: int
    target: int
    target_T_source: np.ndarray
    registered: bool  # refined by ICP (else the odometry's relative pose)


@dataclass
class PoseGraphResult:
    poses: np.ndarray        # (K, 4, 4) optimised world_T_level
    in_graph: list[bool]     # per loop: accepted by ICP and consistent with the odometry and the other loops
    odometry_chi2: list[float]  # per loop: squared Mahalanobis distance to the odometry (nan: not verified)


def odometry_edges(levels: np.ndarray, clouds: list[RegistrationCloud] | None = None, stages_m: tuple = (0.6, 0.3),
                   min_fitness: float = 0.6, history: int = 3, progress=None) -> list[OdometryEdge]:
    """One edge a keyframe to the one before it: the odometry's relative pose, refined (when `clouds` are given)
    by ICP of the keyframe's cloud against the `history` keyframes before it."""
    edges = []
    for k in range(1, len(levels)):
        T, ok = invert(levels[k - 1]) @ levels[k], False
        if clouds is not None:
            result, Tr = icp_coarse_to_fine(to_o3d(clouds[k]), _history(clouds, levels, k, history), T, stages_m, 15)
            if result.fitness >= min_fitness:
                T, ok = Tr, True
        edges.append(OdometryEdge(k, k - 1, T, ok))
        if progress is not None:
            progress()
    return edges


def _history(clouds, levels, k, history):
    """Keyframes k-history .. k-1 in the frame of k-1."""
    inv = invert(levels[k - 1])
    target = o3d.geometry.PointCloud()
    for j in range(max(0, k - history), k):
        target += to_o3d(clouds[j], inv @ levels[j])
    return target


def optimise(levels: np.ndarray, edges: list[OdometryEdge], loops: list[Loop],
             drift: FrontEndDrift = HISC_ODOM_DRIFT, gate: GateParams = GateParams()) -> PoseGraphResult:
    """Optimised world_T_level of every keyframe, the first held fixed. The odometry edges carry the drift
    model's information; the loops kept by the consistency test carry their ICP information with its floor, and
    are certain edges (Open3D's line process would weigh them again by a residual scale of its own)."""
    edge_covs = [edge_covariance(e.target_T_source, drift) for e in edges]
    verified = [i for i, lp in enumerate(loops) if lp.accepted]
    loop_covs = {i: loop_covariance(loops[i].information, loops[i].rmse_m, gate) for i in verified}
    flags, d2 = consistent_loops(OdometryChain([e.target_T_source for e in edges], edge_covs),
                                 [(loops[i].query, loops[i].match, loops[i].match_T_query, loop_covs[i])
                                  for i in verified], gate)
    in_graph, chi2 = [False] * len(loops), [float("nan")] * len(loops)
    for i, ok, v in zip(verified, flags, d2):
        in_graph[i], chi2[i] = ok, v
    if not any(in_graph) and not any(e.registered for e in edges):
        return PoseGraphResult(levels.copy(), in_graph, chi2)
    graph = reg.PoseGraph()
    for pose in levels:
        graph.nodes.append(reg.PoseGraphNode(pose))
    for e, cov in zip(edges, edge_covs):
        graph.edges.append(reg.PoseGraphEdge(e.source, e.target, e.target_T_source, np.linalg.inv(cov),
                                             uncertain=False))
    for i in verified:
        if in_graph[i]:
            lp = loops[i]
            graph.edges.append(reg.PoseGraphEdge(lp.query, lp.match, lp.match_T_query, np.linalg.inv(loop_covs[i]),
                                                 uncertain=False))
    option = reg.GlobalOptimizationOption(reference_node=0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                reg.GlobalOptimizationConvergenceCriteria(), option)
    return PoseGraphResult(np.stack([np.asarray(n.pose) for n in graph.nodes]), in_graph, chi2)


def corrected_trajectory(traj: Trajectory, key_times: np.ndarray, levels: np.ndarray,
                         optimised: np.ndarray) -> Trajectory:
    """Every pose of the odometry moved by the keyframe correction (optimised @ inverse(odometry) of the level
    frames), interpolated between keyframes in time."""
    corrections = optimised @ invert(levels)
    c = interpolate_poses(key_times, corrections, traj.times)
    return Trajectory(traj.times.copy(), c @ traj.poses)
