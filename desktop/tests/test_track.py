"""The second person's tracker piece by piece on constructed cases: the static map, the cluster detector, the
choice of the box nearest the IMU's prediction with gaps and a distractor, translation ICP of visible vertices,
the yaw refinement."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.localize.imu_pose import rest_joints
from hisc4d.track.association import TrackParams, gap_filled_offset, track
from hisc4d.track.background import SeenThrough, StaticMap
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
    assert static.dynamic(again, np.array([0.0, 0.0, 1.7])).mean() < 0.01
    assert static.dynamic(person, np.array([0.0, 0.0, 1.7])).all()


def wall_seen_from(sensor: np.ndarray, yaw_deg: float, wall_y: float = 26.0, columns: int = 1024) -> np.ndarray:
    """The returns on a wall (y = wall_y, 0-6 m high) of a 1024-column, 0.35-degree-row scanner at `sensor`,
    turned by yaw_deg: one return a beam, so the returns lie a beam spacing apart (16 cm at 26 m)."""
    az = np.radians(np.arange(60.0, 120.0, 360.0 / columns) + yaw_deg)
    el = np.radians(np.arange(-22.5, 22.5, 45.0 / 128))
    a, e = np.meshgrid(az, el)
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    t = (wall_y - sensor[1]) / d[:, 1]
    p = sensor + t[:, None] * d
    return p[(p[:, 2] > 0) & (p[:, 2] < 6)]


def test_static_map_keeps_far_walls_static_and_a_person_near_a_wall_moving():
    sensor = np.array([0.0, 0.0, 1.7])
    # the map: the wall from two keyframes 4 m apart; the frame: from between them, its pose 0.3 degrees off
    wall_map = np.vstack([wall_seen_from(sensor + [2.0, 0.0, 0.0], 0.0), wall_seen_from(sensor + [-2.0, 0.0, 0.0], 0.1)])
    rng = np.random.default_rng(4)
    near_wall = np.c_[rng.uniform(-2, 2, 4000), np.full(4000, 3.25), rng.uniform(0, 2.5, 4000)]
    static = StaticMap.of_points(np.vstack([wall_map, near_wall]), 0.05)
    frame = wall_seen_from(sensor, 0.3)
    assert len(frame) > 1000
    assert static.dynamic(frame, sensor).mean() < 0.001  # 14 cm of pose error and 16 cm between the map's points
    person = np.c_[rng.normal(0.5, 0.15, 500), rng.uniform(2.8, 3.05, 500), rng.uniform(0.3, 1.7, 500)]
    assert static.dynamic(person, sensor).all()  # its back 20 cm before a wall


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


def cast(sensor: np.ndarray, person: bool) -> np.ndarray:
    """A 1024-column scan over the front half (128 beams, +-22.5 degrees) of a floor (z = 0), a wall (y = 6 m) and,
    if `person`, a person (a 0.2 m cylinder 1.8 m high at (0, 3)): the nearest hit of each beam within 40 m."""
    az = np.radians(np.arange(30.0, 150.0, 360.0 / 1024))
    a, e = np.meshgrid(az, np.radians(ALTITUDES))
    d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.stack([np.where(d[:, 2] < 0, -sensor[2] / d[:, 2], np.inf),
                      np.where(d[:, 1] > 0, (6.0 - sensor[1]) / d[:, 1], np.inf)], 1)
        if person:  # the ray's nearest approach to the cylinder's axis, then its entry
            o = sensor[:2] - [0.0, 3.0]
            dd = d[:, :2]
            qa, qb, qc = (dd ** 2).sum(1), 2 * (o * dd).sum(1), (o ** 2).sum() - 0.2 ** 2
            disc = qb ** 2 - 4 * qa * qc
            tc = (-qb - np.sqrt(np.where(disc > 0, disc, np.nan))) / (2 * qa)
            z = sensor[2] + tc * d[:, 2]
            t = np.c_[t, np.where((disc > 0) & (tc > 0) & (z > 0) & (z < 1.8), tc, np.inf)]
    t = t.min(1)
    ok = t < 40.0
    return sensor + t[ok, None] * d[ok]


def test_map_points_seen_through_are_not_the_scene():
    """The map was built while the second person stood at (0, 3): its returns are in it. Once it has gone, the
    beams through that spot reach the wall behind: those map points are seen through, the floor and wall not."""
    sensor = np.array([0.0, 0.0, 1.7])
    pose = np.eye(4)
    pose[:3, 3] = sensor
    built = cast(sensor, person=True)
    seen = SeenThrough(built, np.sort(np.radians(ALTITUDES)), 1024)
    for shift in ([0.0, 0.0, 0.0], [0.3, 0.1, 0.0], [-0.3, 0.2, 0.0]):  # three frames, the wearer moving
        pose[:3, 3] = sensor + shift
        seen.add(cast(sensor + shift, person=False), pose)
    on_person = np.linalg.norm(built[:, :2] - [0.0, 3.0], axis=1) < 0.25
    assert on_person.sum() > 100
    transient = seen.counts >= 2
    assert transient[on_person].mean() > 0.95
    assert transient[~on_person].sum() == 0
    static = StaticMap.of_points(seen.static_points(2), 0.05)
    back = cast(sensor, person=True)  # the person stands there again
    moving = static.dynamic(back, sensor)
    back_on_person = np.linalg.norm(back[:, :2] - [0.0, 3.0], axis=1) < 0.25
    assert moving[back_on_person].mean() > 0.9 and moving[~back_on_person].mean() < 0.01
    assert StaticMap.of_points(built, 0.05).dynamic(back, sensor)[back_on_person].mean() < 0.05  # without the test


def box(xy) -> Box:
    return Box(np.r_[xy, 0.9], np.array([0.5, 0.5, 1.7]))


def walk_beside(n: int = 400, rate: float = 20.0, side_m: float = 1.0):
    """The wearer standing 2 s, then walking a quarter circle of 6 m radius; the second person `side_m` to its left
    the whole time. The second suit's path drifts and starts elsewhere."""
    t = np.arange(n) / rate
    s = np.clip(t - 2.0, 0, None) * 1.2 / 6.0  # angle along the arc
    wearer = np.c_[6.0 * np.sin(s), 6.0 * (1 - np.cos(s))]
    heading = np.c_[np.cos(s), np.sin(s)]
    second = wearer + side_m * np.c_[-heading[:, 1], heading[:, 0]]
    imu = second + np.c_[0.02 * t, -0.01 * t] + [-3.0, 4.0]
    return wearer, second, imu


def test_track_never_takes_the_wearer_walking_beside_at_1_m():
    rng = np.random.default_rng(5)
    wearer, second, imu = walk_beside()
    boxes = []
    for i in range(len(wearer)):
        frame = [box(wearer[i] + rng.normal(0, 0.05, 2))]  # the wearer's own shoulders and arms, in every scan
        if rng.random() < 0.7:
            frame.append(box(second[i] + rng.normal(0, 0.03, 2)))
        boxes.append(frame)
    wearer_localised = wearer + rng.normal(0, 0.02, wearer.shape)
    tr = track(boxes, imu, 20.0, TrackParams(), wearer_xy=wearer_localised)
    taken = tr.box_xy[tr.accepted]
    assert tr.accepted.sum() > 0.6 * len(wearer)
    assert np.linalg.norm(taken - wearer[tr.accepted], axis=1).min() > 0.8  # never the wearer
    assert np.linalg.norm(tr.position_xy - second, axis=1).max() < 0.1


def test_track_starts_on_the_person_not_on_a_static_box_while_the_suit_stands_still():
    """The second person stands still, hidden (behind the wearer) but for a few frames, walks, and stands hidden
    again; a static box (a wall's returns the map missed) is seen in most frames and crumbs come and go. While the
    suit stands still the static box fits its motion as well as the person does: only the walk tells them apart."""
    rng = np.random.default_rng(6)
    n, rate = 600, 20.0
    t = np.arange(n) / rate
    s = np.clip(t - 8.0, 0, 12.0)  # standing 8 s, walking 12 s, standing
    truth = np.c_[-1.0 + 2.5 * np.sin(0.25 * s), -3.6 - 0.6 * s]
    imu = truth + np.c_[0.015 * t, 0.01 * t] + [1.0, 3.6]  # the suit placed at W's origin, drifting
    clutter = np.array([11.7, -2.9])
    boxes = []
    for i in range(n):
        walking = 0.0 < s[i] < 12.0
        frame = [box(clutter + rng.normal(0, 0.03, 2))] if rng.random() < 0.9 else []
        if (walking and rng.random() < 0.7) or 120 <= i < 125:
            frame.append(box(truth[i] + rng.normal(0, 0.03, 2)))
        frame += [box(rng.uniform([-3, -27], [12, 2])) for _ in range(rng.poisson(1.0))]
        boxes.append(frame)
    tr = track(boxes, imu, rate, TrackParams())
    assert np.linalg.norm(tr.box_xy[tr.start_frame] - truth[tr.start_frame]) < 0.1
    assert np.all(np.linalg.norm(tr.box_xy[tr.accepted] - truth[tr.accepted], axis=1) < 0.2)  # never clutter
    err = np.linalg.norm(tr.position_xy - truth, axis=1)
    assert err[(s > 0) & (s < 12)].max() < 0.1
    assert err.max() < 0.25  # hidden for 10 s at the end: the suit's drift since


def test_gap_filled_offset_moves_as_the_suit_between_placed_frames():
    truth, imu = walk(300)
    placed = np.zeros(300, bool)
    placed[[20, 21, 22, 23, 24, 25, 200, 201, 202, 203, 204]] = True
    xy = np.full((300, 2), np.nan)
    xy[placed] = truth[placed]
    xy[22] += [0.5, 0.0]  # one bad registration among its neighbours
    offset = gap_filled_offset(placed, xy, imu, 20.0, TrackParams())
    err = np.linalg.norm(imu + offset - truth, axis=1)
    # elsewhere the suit's motion: off by at most its drift (2.5 cm/s) since the nearest placed frame
    since_s = np.abs(np.arange(300)[:, None] - np.flatnonzero(placed)[None]).min(1) / 20.0
    assert np.all(err <= 0.025 * since_s + 0.015), (err - 0.025 * since_s).max()
    assert err[placed].max() < 0.015  # the bad one too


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


def test_icp_pairs_no_vertex_that_the_crop_could_not_keep(body):
    """The crop drops the returns within the static map's tolerance of the floor: the feet. Paired with the lowest
    kept points, the feet's vertices lift the body; left out, they do not."""
    pose = np.zeros((1, 72))
    pose[0, :3] = (Rotation.from_euler("z", 30, degrees=True) * Rotation.from_euler("x", 90, degrees=True)).as_rotvec()
    verts, _ = posed(body, pose, np.array([[2.0, 0.5, 0.0]]), np.zeros(10))
    verts = verts[0] - [0.0, 0.0, verts[0][:, 2].min()]  # standing on the floor z = 0
    sensor = np.eye(4)  # on a helmet, tilted 45 degrees down: the feet in view
    sensor[:3, :3], sensor[:3, 3] = Rotation.from_euler("y", 45, degrees=True).as_matrix(), [0.0, 0.0, 1.7]
    from hisc4d.metrics.scene import visible_vertices
    from hisc4d.track.frames import to_sensor

    true_shift = np.array([0.08, -0.05, 0.0])
    seen = verts[visible_vertices(to_sensor(sensor, verts), ALTITUDES, 1024)] + true_shift
    assert (seen[:, 2] < 0.1).sum() > 20  # feet seen
    above_floor = lambda p: p[:, 2] >= 0.1
    points = seen[above_floor(seen)]
    kept, _ = icp_translation(verts, sensor, points, ALTITUDES, 1024, IcpParams(), above_floor)
    assert np.linalg.norm(kept - true_shift) < 0.01, kept
    lifted, _ = icp_translation(verts, sensor, points, ALTITUDES, 1024, IcpParams())
    assert lifted[2] > 0.01, lifted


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
