"""The pose graph on constructed cases: the drift model's uncertainties, the loops' consistency test, and what a
right and a wrong loop do to a good and a drifting odometry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.slam.consistency import (FrontEndDrift, GateParams, HISC_ODOM_DRIFT, OdometryChain, compose,
                                     consistent_loops, edge_covariance, inverse, loop_covariance,
                                     mahalanobis2)
from hisc4d.slam.loop_closure import Loop
from hisc4d.slam.pose_graph import OdometryEdge, odometry_edges, optimise
from hisc4d.slam.trajectory import invert

ICP_LIKE = np.diag([1e4, 1e4, 1e4, 1e3, 1e3, 1e3])  # as ICP's between two keyframe clouds


def pose(yaw=0.0, xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("Z", yaw).as_matrix()
    T[:3, 3] = xyz
    return T


def _chain(n: int, step_m: float, drift_y_per_m: float = 0.0) -> np.ndarray:
    """world_T_level of keyframes `step_m` apart along x and back (an out-and-back walk), drifting sideways."""
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    half = n // 2
    for k in range(n):
        x = step_m * (k if k <= half else n - 1 - k)
        poses[k, 0, 3] = x + (0.0 if k <= half else 0.05)  # the way back 5 cm beside the way out
        poses[k, 1, 3] = drift_y_per_m * step_m * k
    return poses


def _loop(query: int, match: int, T: np.ndarray) -> Loop:
    return Loop(query, match, 0.1, 0.8, 0.08, T, ICP_LIKE, True)


def test_a_straight_chain_adds_up_its_edges_variances():
    drift = FrontEndDrift(translation_pct=1.0, rotation_deg_per_m=0.0, rotation_pct=0.0, floor_m=0.0, floor_deg=0.0)
    edges = [pose(xyz=(2, 0, 0))] * 5
    covs = [edge_covariance(T, drift) for T in edges]
    assert covs[0][3, 3] == pytest.approx(0.02 ** 2)  # 1 % of 2 m
    T, cov = OdometryChain(edges, covs).relative(1, 4)
    assert T[0, 3] == pytest.approx(6.0)
    assert np.diag(cov)[3:] == pytest.approx([3 * 0.02 ** 2] * 3)
    back_T, back_cov = OdometryChain(edges, covs).relative(4, 1)
    assert back_T[0, 3] == pytest.approx(-6.0)
    assert np.diag(back_cov)[3:] == pytest.approx([3 * 0.02 ** 2] * 3)


def test_a_heading_error_at_the_start_moves_the_end_sideways_by_its_lever():
    """The first edge's yaw sigma s (a turn about keyframe 0) on a 10 m straight walk: seen from the end, the
    start is s x 10 m off sideways, and the end's heading s off."""
    s = np.radians(0.5)
    covs = [np.diag([0, 0, s ** 2, 0, 0, 0])] + [np.zeros((6, 6))] * 4
    T, cov = OdometryChain([pose(xyz=(2, 0, 0))] * 5, covs).relative(0, 5)
    assert np.diag(cov) == pytest.approx([0, 0, s ** 2, 0, 0, 0])  # a twist about frame 0's origin
    _, from_end = inverse((T, cov))
    assert np.sqrt(from_end[4, 4]) == pytest.approx(s * 10.0, rel=1e-6)
    assert np.sqrt(from_end[2, 2]) == pytest.approx(s, rel=1e-6)
    assert np.allclose(OdometryChain([pose(xyz=(2, 0, 0))] * 5, covs).relative(5, 0)[1], from_end)


def test_a_loop_is_no_surer_than_its_floor():
    cov = loop_covariance(ICP_LIKE * 1e6, 0.05, GateParams(loop_floor_m=0.02, loop_floor_deg=0.2))
    assert np.sqrt(cov[3, 3]) == pytest.approx(0.02, rel=1e-3)
    assert np.degrees(np.sqrt(cov[0, 0])) == pytest.approx(0.2, rel=1e-3)
    weak = ICP_LIKE.copy()
    weak[3, 3] = 1e-2  # a hall's length: ICP cannot tell where along it
    assert np.sqrt(loop_covariance(weak, 0.05, GateParams())[3, 3]) > 0.4


def test_the_gate_keeps_loops_that_agree_and_leaves_out_one_that_slid():
    """Three loops of a walk whose odometry drifts 2 cm a metre (declared so): two at the true places, one that
    slid 0.5 m along the wall. The odometry's drift could explain each of them; only the wrong one disagrees
    with the other two."""
    truth, levels = _chain(21, 2.0), _chain(21, 2.0, drift_y_per_m=0.02)
    edges = odometry_edges(levels)
    drift = FrontEndDrift(translation_pct=3.0, rotation_deg_per_m=0.5)
    covs = [edge_covariance(e.target_T_source, drift) for e in edges]
    chain = OdometryChain([e.target_T_source for e in edges], covs)
    slid = invert(truth[2]) @ truth[18]
    slid[0, 3] += 0.5
    loops = [(20, 0, invert(truth[0]) @ truth[20]), (19, 1, invert(truth[1]) @ truth[19]), (18, 2, slid)]
    cov = loop_covariance(ICP_LIKE, 0.08, GateParams())
    flags, d2 = consistent_loops(chain, [(q, m, T, cov) for q, m, T in loops])
    assert flags == [True, True, False]
    assert max(d2) < 16.8  # each alone passes the odometry test
    pair = compose((loops[0][2], cov), chain.relative(20, 19), (invert(loops[1][2]), cov), chain.relative(1, 0))
    assert mahalanobis2(*pair) < 1.0


def test_a_loop_that_disagrees_with_a_good_odometry_does_not_bend_it():
    """A walk out and back with odometry right to the centimetre, and a loop whose ICP put the end 0.4 m beside
    where it was (a person in the keyframe's cloud, a hall's weak direction): hisc-odom's drift cannot explain
    0.4 m over 40 m, so the loop stays out of the graph."""
    levels = _chain(21, 2.0)
    wrong = invert(levels[0]) @ levels[-1]
    wrong[1, 3] += 0.4
    result = optimise(levels, odometry_edges(levels), [_loop(20, 0, wrong)], HISC_ODOM_DRIFT)
    assert result.in_graph == [False]
    assert result.odometry_chi2[0] > 16.8
    assert np.abs(result.poses - levels).max() < 1e-9


def test_a_loop_takes_out_the_drift_of_an_odometry_that_drifted():
    """The same walk drifting 2 cm a metre sideways (0.8 m at the end), its front end declared as drifting (as
    hisc4d map's default for a trajectory given by --odom): the loop at the true place takes out most of it."""
    truth, levels = _chain(21, 2.0), _chain(21, 2.0, drift_y_per_m=0.02)
    result = optimise(levels, odometry_edges(levels), [_loop(20, 0, invert(truth[0]) @ truth[-1])],
                      FrontEndDrift(translation_pct=3.0, rotation_deg_per_m=0.5))
    assert result.in_graph == [True]
    end = result.poses[-1, :3, 3]
    assert np.linalg.norm(end - truth[-1, :3, 3]) < 0.2 * np.linalg.norm(levels[-1, :3, 3] - truth[-1, :3, 3])
    assert np.abs(result.poses[0] - levels[0]).max() < 1e-9  # the first keyframe holds


def test_the_same_drift_is_kept_when_the_front_end_is_declared_good():
    """The other side of the trade: a front end that drifts far more than it is declared to keeps its drift (the
    loop is taken for a wrong one). hisc4d map --odom-drift declares a worse one."""
    truth, levels = _chain(21, 2.0), _chain(21, 2.0, drift_y_per_m=0.02)
    result = optimise(levels, odometry_edges(levels), [_loop(20, 0, invert(truth[0]) @ truth[-1])], HISC_ODOM_DRIFT)
    assert result.in_graph == [False]


def test_a_right_loop_on_a_good_odometry_barely_moves_it():
    levels = _chain(21, 2.0)
    right = invert(levels[0]) @ levels[-1]
    right[1, 3] += 0.01  # within the loop's own 2 cm
    result = optimise(levels, odometry_edges(levels), [_loop(20, 0, right)], HISC_ODOM_DRIFT)
    assert result.in_graph == [True]
    assert 0 < np.linalg.norm(result.poses[:, :3, 3] - levels[:, :3, 3], axis=1).max() < 0.01


def test_edges_refined_by_icp_are_marked():
    edges = odometry_edges(_chain(3, 2.0))
    assert [(e.source, e.target, e.registered) for e in edges] == [(1, 0, False), (2, 1, False)]
    assert isinstance(edges[0], OdometryEdge)


def _room_points(rng: np.random.Generator) -> np.ndarray:
    """A 12 m x 5 m hall, 3 m high, with two pillars: a floor and walls sampled every few centimetres."""
    n = 30000
    u = rng.uniform(size=(n, 2))
    floor = np.column_stack([u[:, 0] * 12, u[:, 1] * 5, np.zeros(n)])
    walls = []
    for x0, y0, x1, y1 in ((0, 0, 12, 0), (0, 5, 12, 5), (0, 0, 0, 5), (12, 0, 12, 5),
                           (4, 1, 4.4, 1), (4.4, 1, 4.4, 1.4), (8, 3.5, 8.4, 3.5), (8, 3.5, 8, 3.9)):
        t, h = rng.uniform(size=(n // 4, 1)), rng.uniform(0, 3, size=(n // 4, 1))
        walls.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0), h]))
    return np.vstack([floor, *walls]) + rng.normal(0, 0.005, size=(n + 2 * n, 3))


def test_an_accepted_loop_is_refined_on_finer_clouds_and_a_rejected_one_left_alone():
    from hisc4d.slam.loop_closure import LoopParams, refine_loops
    from hisc4d.slam.trajectory import transform_points

    rng = np.random.default_rng(3)
    room = _room_points(rng)
    levels = np.stack([pose(0.1 * k, (1.5 + 1.0 * k, 2.5, 1.7)) for k in range(9)])
    clouds = [transform_points(invert(T), room[np.linalg.norm(room[:, :2] - T[:2, 3], axis=1) < 7]) for T in levels]
    truth = invert(levels[1]) @ levels[7]
    off = truth.copy()
    off[:3, 3] += [0.12, -0.08, 0.0]  # where a coarse ICP stopped
    loops = [_loop(7, 1, off), Loop(8, 0, 0.1, 0.3, 0.2, off, ICP_LIKE, False)]
    fine = refine_loops(loops, lambda k: clouds[k], levels, LoopParams(neighbours=1))
    assert np.linalg.norm((invert(truth) @ fine[0].match_T_query)[:3, 3]) < 0.01
    assert fine[0].accepted and fine[0].fitness > 0.5 and fine[0].information[5, 5] > 0
    assert fine[1] is loops[1]
