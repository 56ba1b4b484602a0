"""The scripted capture motion: protocol events, feet planted on a ramp and steps, the suit's errors and clock."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.mocap.pns_datagram import decode_datagram, encode_binary
from hisc4d.mocap.smpl_convert import bvh_to_smpl
from hisc4d.sim.motion import (R_WORLD_SMPL, ShapedBody, inertial_suit_errors, pn_studio_frames,
                               script_capture)

RATE = 100.0
START_XY = (0.0, 0.0)
START_YAW = 0.0
ROUTE = np.array([[6.0, 0.0, 0.0], [6.0, 4.0, 0.0], [0.0, 4.0, 0.0]])
DURATION = 32.0


def floor_height(x, y):
    """Flat, a ramp of 8 % up to 0.24 m on the first leg, and three 8 cm steps down on the third."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ramp = np.clip(0.08 * (x - 2.0), 0.0, 0.24)
    steps = 0.08 * np.clip(np.floor((x - 4.0) / 0.3) + 1, 0, 3)
    return np.where(y < 2.0, ramp, steps)


@pytest.fixture(scope="module")
def body():
    return BodyModel.load()


@pytest.fixture(scope="module")
def capture(body):
    return script_capture(ROUTE, floor_height, START_XY, START_YAW, DURATION, seed=7, body=body)


def foot_vertices(body, person):
    """side -> (N, S, 3) the real mesh's heel and toe vertices."""
    sets = {s: np.concatenate([body.regions.heel[s], body.regions.toe[s]]) for s in ("left", "right")}
    chosen = np.concatenate(list(sets.values()))
    out = []
    with torch.no_grad():
        for a in range(0, person.poses.shape[0], 800):
            res = body(torch.as_tensor(person.poses[a:a + 800], dtype=torch.float32),
                       torch.as_tensor(person.betas, dtype=torch.float32),
                       torch.as_tensor(person.trans[a:a + 800], dtype=torch.float32))
            out.append(res.vertices[:, chosen].numpy().astype(float))
    v = np.concatenate(out)
    split = len(sets["left"])
    return {"left": v[:, :split], "right": v[:, split:]}


def test_deterministic_for_a_seed(capture, body):
    again = script_capture(ROUTE, floor_height, START_XY, START_YAW, DURATION, seed=7, body=body)
    for a, b in ((capture.wearer, again.wearer), (capture.second, again.second)):
        np.testing.assert_array_equal(a.poses, b.poses)
        np.testing.assert_array_equal(a.trans, b.trans)
        np.testing.assert_array_equal(a.betas, b.betas)
    assert again.start_jump_apex_s == capture.start_jump_apex_s
    other = script_capture(ROUTE, floor_height, START_XY, START_YAW, DURATION, seed=8, body=body)
    assert not np.allclose(other.wearer.trans, capture.wearer.trans)


def test_shapes_and_a_pose_start(capture):
    n = int(DURATION * RATE)
    for p in (capture.wearer, capture.second):
        assert p.poses.shape == (n, 72) and p.trans.shape == (n, 3) and p.betas.shape == (10,)
        assert np.isfinite(p.poses).all() and np.isfinite(p.trans).all()
    a_pose_end = capture.events["a_pose"][1]
    assert 2.0 <= a_pose_end <= 3.0
    still = capture.times_s < a_pose_end - 0.1
    assert np.ptp(capture.wearer.pelvis[still], axis=0).max() < 0.01  # standing still by the marker


def test_start_and_end_jumps_at_the_reported_times(capture):
    w = capture.wearer
    t = capture.times_s
    standing = np.median(w.pelvis[t < capture.events["a_pose"][1], 2])
    for name, apex in (("start_jump", capture.start_jump_apex_s), ("end_jump", capture.end_jump_apex_s)):
        lo, hi = capture.events[name]
        assert lo < apex < hi
        f = int(round(apex * RATE))
        floor = floor_height(*w.pelvis[f, :2])
        assert w.pelvis[f, 2] - floor - (standing - floor_height(*START_XY)) > 0.15
        window = (t > apex - 0.5) & (t < apex + 0.5)
        assert w.pelvis[f, 2] == pytest.approx(w.pelvis[window, 2].max())
        assert not w.contact[f].any()  # both feet off the ground at the apex
    assert capture.start_jump_apex_s < capture.events["walk"][0] < capture.events["walk"][1] < \
        capture.end_jump_apex_s


def test_second_person_starts_5_m_ahead_facing_the_same_way(capture):
    gap = capture.second.pelvis[0, :2] - capture.wearer.pelvis[0, :2]
    assert np.linalg.norm(gap) == pytest.approx(5.0, abs=0.2)
    assert gap @ np.array([np.cos(START_YAW), np.sin(START_YAW)]) > 4.8
    assert capture.second.yaw[0] == pytest.approx(START_YAW)


def test_both_walk_the_route_and_come_back(capture):
    w, s = capture.wearer, capture.second
    reached = [np.linalg.norm(w.pelvis[:, :2] - p[:2], axis=1).min() for p in ROUTE]
    assert max(reached) < 0.8
    assert np.linalg.norm(w.pelvis[-1, :2] - np.array(START_XY)) < 1.0
    assert np.linalg.norm(s.pelvis[-1, :2] - np.array(START_XY)) < 2.5
    walking = (capture.times_s > capture.events["walk"][0] + 3) & (capture.times_s < capture.events["side_by_side"][0])
    ahead = np.linalg.norm(s.pelvis[walking, :2] - w.pelvis[walking, :2], axis=1)
    assert 1.5 < np.median(ahead) < 5.5


def test_standing_feet_are_on_the_floor_and_do_not_slide(capture, body):
    for person in (capture.wearer, capture.second):
        verts = foot_vertices(body, person)
        for i, side in enumerate(("left", "right")):
            v = verts[side]
            height = v[..., 2] - floor_height(v[..., 0], v[..., 1])
            lowest = height.argmin(axis=1)
            rows = np.arange(1, len(v))
            low_now, low_before = height[rows, lowest[rows]], height[rows - 1, lowest[rows]]
            moved = np.linalg.norm(v[rows, lowest[rows], :2] - v[rows - 1, lowest[rows], :2], axis=1)
            on_floor = (low_now < 0.01) & (low_before < 0.01)
            standing = person.contact[1:, i] & person.contact[:-1, i]
            assert standing.sum() > 0.3 * len(rows)
            assert moved[standing].max() < 0.01, f"{person.name} {side} foot slides while standing"
            assert np.mean(moved[on_floor] < 0.01) > 0.99, f"{person.name} {side} foot slides near the floor"
            touching = height[person.contact[:, i]].min(axis=1)
            assert np.abs(touching).max() < 0.01, f"{person.name} {side} standing foot off the ramp or steps"
            assert np.mean(height.min(axis=1) > -0.01) > 0.995


def test_suit_drift_grows_with_distance_and_height_ignores_the_floor(capture):
    w = capture.wearer
    early, late, fraction = [], [], []
    for seed in range(12):
        rep = inertial_suit_errors(w, RATE, seed)
        d = rep.distance_travelled
        err = np.linalg.norm(rep.position_error[:, :2], axis=1)
        early.append(err[np.searchsorted(d, 0.15 * d[-1])])
        late.append(err[-1])
        fraction.append(err[-1] / d[-1])
    assert np.mean(late) > 2 * np.mean(early)
    assert 0.005 < np.mean(fraction) < 0.08  # a few % of the distance travelled
    assert max(fraction) < 0.15
    rep = inertial_suit_errors(w, RATE, 3)
    # the suit's hips stay at their height above the floor they stand on, whatever the floor's real height
    true = np.interp(rep.lidar_time_s, capture.times_s, w.pelvis[:, 2] - floor_height(*w.pelvis[:, :2].T))
    on_plateau = np.interp(rep.lidar_time_s, capture.times_s, floor_height(*w.pelvis[:, :2].T)) > 0.2
    assert on_plateau.sum() > 100
    suit_z = rep.trans[:, 2] + (w.pelvis[0] - w.trans[0])[2]
    assert np.median(np.abs(suit_z[on_plateau] - true[on_plateau])) < 0.03
    heading_deg = np.degrees(np.abs(rep.heading_drift[-1]))
    assert heading_deg < 10


def test_suit_clock_maps_times(capture):
    rep = inertial_suit_errors(capture.wearer, RATE, 5)
    c = rep.clock
    assert 50 <= abs(c.ppm) <= 200
    t = np.linspace(0, 30, 7)
    np.testing.assert_allclose(c.to_lidar(c.to_mocap(t)), t, atol=1e-12)
    np.testing.assert_allclose(rep.mocap_time_s, rep.frame_index / RATE)
    np.testing.assert_allclose(rep.lidar_time_s, c.offset_s + rep.mocap_time_s * c.rate, atol=1e-12)
    slope, intercept = np.polyfit(rep.mocap_time_s, rep.lidar_time_s, 1)
    assert slope == pytest.approx(c.rate, abs=1e-9) and intercept == pytest.approx(c.offset_s, abs=1e-6)
    assert rep.lidar_time_s[0] >= 0 and rep.lidar_time_s[-1] <= DURATION
    lag = rep.receive_time_s - rep.lidar_time_s
    assert lag.min() > 0 and lag.max() < 0.05 and lag.std() > 1e-4
    assert 0 < (~rep.valid).sum() < 0.05 * len(rep.valid)
    # the pose the suit reports at frame k is the truth at that frame's LiDAR time (plus the pose noise)
    w = capture.wearer
    k = len(rep.frame_index) // 2
    f = rep.lidar_time_s[k] * RATE
    truth = np.interp(f, np.arange(len(w.poses)), w.poses[:, 3 * 4 + 0])  # left knee, x component
    assert abs(rep.poses[k, 12] - truth) < np.radians(10)


def test_pn_studio_frames_encode_and_convert_back(capture, body):
    w = capture.wearer
    frames = slice(300, 340)
    bvh = pn_studio_frames(w.poses[frames], w.trans[frames], w.betas, body)
    assert len(bvh.joints) == 59 and bvh.motion.shape == (40, 354)
    assert all(j.rotation_order == "YXZ" for j in bvh.joints)
    names = {j.name for j in bvh.joints}
    assert {"Hips", "Neck1", "Spine2", "LeftHandPinky3", "RightInHandIndex", "LeftFoot"} <= names
    packet = decode_datagram(encode_binary(bvh.motion[0], 0, "wearer", 300))
    np.testing.assert_allclose(packet.values, bvh.motion[0].astype(np.float32))
    shape = ShapedBody.of(body, w.betas)
    back = bvh_to_smpl(bvh, shape.joints)
    pelvis_smpl = (w.trans[frames] + shape.joints[0]) @ R_WORLD_SMPL  # world -> PN's Y-up frame
    np.testing.assert_allclose(back.trans + shape.joints[0], pelvis_smpl, atol=1e-4)
