"""The second person's tracker piece by piece on constructed cases: the static map, the cluster detector, the
choice of the box nearest the IMU's prediction with gaps and a distractor, translation ICP of visible vertices,
the yaw refinement."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.localize.imu_pose import rest_joints
from hisc4d.track.association import TrackParams, track
from hisc4d.track.background import StaticMap
from hisc4d.track.detector import Box, ClusterDetector
from hisc4d.track.second_person import IcpParams, icp_translation, posed, refine_yaw

ALTITUDES = np.linspace(-22.5, 22.5, 128)


@pytest.fixture(scope="module")
def body() -> BodyModel:
    return BodyModel.load()


def floor(n: int, rng, half: float = 5.0) -> np.ndarray:
    return np.c_[rng.uniform(-half, half, (n, 2)), rng.normal(0, 0.005, n)]


def test_static_map_keeps_what_moved():
    rng = np.random.default_rng(0)
    static = StaticMap.of_points(floor(200_000, rng), 0.05)
    again = floor(5000, rng, 4.0)  # the floor seen again
    person = np.c_[rng.normal(1.0, 0.1, (500, 2)), rng.uniform(0.3, 1.7, 500)]
    assert static.dynamic(again).mean() < 0.01
    assert static.dynamic(person).all()


def test_cluster_detector_boxes_people_only():
    rng = np.random.default_rng(1)
    person = np.c_[rng.normal([2.0, 1.0], 0.12, (800, 2)), rng.uniform(0.05, 1.75, 800)]
    wall = np.c_[rng.uniform(-3, 3, 3000), np.full(3000, 4.0) + rng.normal(0, 0.01, 3000), rng.uniform(0, 2.5, 3000)]
    crumbs = rng.uniform(-5, 5, (6, 3))  # single returns are no one
    boxes = ClusterDetector().detect(np.vstack([person, wall, crumbs]), np.zeros(3))
    assert len(boxes) == 1
    assert np.linalg.norm(boxes[0].center[:2] - [2.0, 1.0]) < 0.1
    assert 1.5 < boxes[0].size[2] < 1.8


def walk(n: int = 300, rate: float = 20.0):
    t = np.arange(n) / rate
    truth = np.c_[3.0 * np.cos(0.2 * t), 3.0 * np.sin(0.2 * t)]
    imu = truth + np.c_[0.02 * t, -0.015 * t] + [5.0, -2.0]  # drifting and starting elsewhere
    return truth, imu


def test_track_follows_the_imu_through_gaps_and_past_a_distractor():
    rng = np.random.default_rng(2)
    truth, imu = walk()
    boxes = []
    for i, p in enumerate(truth):
        frame = []
        if not 120 <= i < 160 and rng.random() > 0.2:  # a 2 s occlusion and random misses
            frame.append(Box(np.r_[p + rng.normal(0, 0.03, 2), 0.9], np.array([0.5, 0.5, 1.7])))
        other = truth[0] + [1.0, 0.2] + [0.0, -0.5 * i / 20.0]  # someone else walking off in a straight line
        frame.append(Box(np.r_[other, 0.9], np.array([0.5, 0.5, 1.7])))
        boxes.append(frame)
    tr = track(boxes, imu, 20.0, TrackParams())
    err = np.linalg.norm(tr.position_xy - truth, axis=1)
    assert err.max() < 0.1, err.max()
    assert not tr.accepted[120:160].any()
    assert np.all(np.linalg.norm(tr.box_xy[tr.accepted] - truth[tr.accepted], axis=1) < 0.2)  # never the distractor


def test_track_without_any_candidate_is_an_error():
    _, imu = walk(10)
    with pytest.raises(ValueError, match="no person-sized candidate"):
        track([[] for _ in range(10)], imu, 20.0)


def test_icp_recovers_the_shift_of_the_visible_side(body):
    rng = np.random.default_rng(3)
    pose = np.zeros((1, 72))
    pose[0, :3] = (Rotation.from_euler("z", 30, degrees=True) * Rotation.from_euler("x", 90, degrees=True)).as_rotvec()
    betas = np.zeros(10)
    verts, _ = posed(body, pose, np.array([[4.0, 0.5, 0.0]]), betas)
    sensor = np.eye(4)
    sensor[:3, 3] = [0.0, 0.0, 1.5]
    true_shift = np.array([0.12, -0.06, 0.03])
    from hisc4d.metrics.scene import visible_vertices

    seen = verts[0][visible_vertices(verts[0] - sensor[:3, 3], ALTITUDES, 1024)]
    points = seen + true_shift + rng.normal(0, 0.005, seen.shape)
    shift, pairs = icp_translation(verts[0], sensor, points, ALTITUDES, 1024, IcpParams())
    assert pairs > 100
    assert np.linalg.norm(shift - true_shift) < 0.01, shift


def test_yaw_refinement_turns_the_suit_path_onto_the_tracked_one(body):
    truth, _ = walk(200)
    n = len(truth)
    betas = np.zeros(10)
    pelvis = rest_joints(body, betas)[0]
    suit_trans = np.c_[truth[:, 0], np.full(n, 0.9), truth[:, 1]]  # suit frame: Y up
    suit_poses = np.zeros((n, 72))
    w_T_s = np.eye(4)
    w_T_s[:3, :3] = [[-1, 0, 0], [0, 0, 1], [0, 1, 0]]
    turned = Rotation.from_euler("z", 12, degrees=True).as_matrix()
    imu = (suit_trans + pelvis) @ w_T_s[:3, :3].T
    tracked = (imu @ turned.T)[:, :2] + [1.0, 2.0]
    _, trans, yaw = refine_yaw(suit_poses, suit_trans, w_T_s, pelvis, imu, tracked, np.ones(n, bool), 0)
    assert abs(np.degrees(yaw) - 12.0) < 0.05
    moved = trans + pelvis
    assert np.allclose(moved[:, :2] - moved[0, :2], tracked - tracked[0], atol=1e-6)


def test_icp_of_a_body_outside_the_beams_leaves_it_where_it_is(body):
    verts, _ = posed(body, np.zeros((1, 72)), np.array([[0.0, 0.0, 30.0]]), np.zeros(10))  # 30 m overhead
    sensor = np.eye(4)
    shift, pairs = icp_translation(verts[0], sensor, verts[0][:50] + 0.1, np.linspace(-10, 10, 16), 1024, IcpParams())
    assert pairs == 0 and np.array_equal(shift, np.zeros(3))
