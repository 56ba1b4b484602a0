"""Pose graph of the keyframes' level frames: odometry edges between neighbours (refined by ICP), loop edges from
verified loops,
solved by Open3D's Levenberg-Marquardt global optimisation (loop edges uncertain: its line process can prune
them); the first keyframe is held fixed."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from hisc4d.slam.loop_closure import Loop, RegistrationCloud, stacked_target, to_o3d
from hisc4d.slam.trajectory import Trajectory, interpolate_poses, invert

reg = o3d.pipelines.registration


@dataclass
class OdometryEdge:
    source: int
    target: int
    target_T_source: np.ndarray
    information: np.ndarray
    registered: bool  # refined by ICP (else the odometry's relative pose)


def odometry_edges(clouds: list[RegistrationCloud], levels: np.ndarray, refine: bool = True,
                   stages_m: tuple = (0.6, 0.3), min_fitness: float = 0.6, history: int = 3,
                   progress=None) -> list[OdometryEdge]:
    """One edge a keyframe to the one before it: the odometry's relative pose, refined (when `refine`) by ICP of
    the keyframe's cloud against the `history` keyframes before it, which takes out the front end's short-range
    scale and heading errors. The information is Open3D's point-cloud information matrix, as for loops."""
    edges = []
    for k in range(1, len(clouds)):
        T = invert(levels[k - 1]) @ levels[k]
        source = to_o3d(clouds[k])
        target = stacked_target(clouds, levels, k - 1, 0) if not refine else _history(clouds, levels, k, history)
        ok = False
        if refine:
            result = None
            Tr = T
            for dist in stages_m:
                result = reg.registration_icp(source, target, dist, Tr, reg.TransformationEstimationPointToPlane(),
                                              reg.ICPConvergenceCriteria(max_iteration=15))
                Tr = result.transformation
            if result.fitness >= min_fitness:
                T, ok = np.asarray(Tr), True
        info = np.asarray(reg.get_information_matrix_from_point_clouds(source, target, stages_m[-1], T))
        edges.append(OdometryEdge(k, k - 1, T, info if info[5, 5] > 0 else np.eye(6), ok))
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
             max_distance: float = 0.3, loop_preference: float = 1.0) -> np.ndarray:
    """Optimised world_T_level of every keyframe (N, 4, 4), the first held fixed."""
    accepted = [lp for lp in loops if lp.accepted]
    if not accepted and not any(e.registered for e in edges):
        return levels.copy()
    graph = reg.PoseGraph()
    for pose in levels:
        graph.nodes.append(reg.PoseGraphNode(pose))
    for e in edges:
        graph.edges.append(reg.PoseGraphEdge(e.source, e.target, e.target_T_source, e.information,
                                             uncertain=False))
    for lp in accepted:
        graph.edges.append(reg.PoseGraphEdge(lp.query, lp.match, lp.match_T_query, lp.information, uncertain=True))
    option = reg.GlobalOptimizationOption(max_correspondence_distance=max_distance, edge_prune_threshold=0.25,
                                          preference_loop_closure=loop_preference, reference_node=0)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                                reg.GlobalOptimizationConvergenceCriteria(), option)
    return np.stack([np.asarray(n.pose) for n in graph.nodes])


def corrected_trajectory(traj: Trajectory, key_times: np.ndarray, levels: np.ndarray,
                         optimised: np.ndarray) -> Trajectory:
    """Every pose of the odometry moved by the keyframe correction (optimised @ inverse(odometry) of the level
    frames), interpolated between keyframes in time."""
    corrections = optimised @ invert(levels)
    c = interpolate_poses(key_times, corrections, traj.times)
    return Trajectory(traj.times.copy(), c @ traj.poses)
