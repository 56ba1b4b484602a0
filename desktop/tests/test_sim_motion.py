"""The scripted capture motion: protocol events, paths along the route, feet planted on a ramp, steps and stairs,
the two people never inside each other, no body inside any scene, the suit's errors and clock."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.mocap.pns_datagram import decode_datagram, encode_binary
from hisc4d.mocap.smpl_convert import bvh_to_smpl
from hisc4d.sim.motion import (R_WORLD_SMPL, ShapedBody, inertial_suit_errors, pn_studio_frames,
                               script_capture)
from hisc4d.sim.scenes import SCENE_NAMES, RISER_M, TREAD_M, make_scene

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


def distance_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly[:-1], poly[1:]
    d = b - a
    w = np.clip(((points[:, None] - a) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    return np.linalg.norm(points[:, None] - (a + w[..., None] * d), axis=-1).min(axis=1)


def largest_turn_per_travel(xy: np.ndarray, travel_m: float) -> float:
    """The most the walking direction turns (net, degrees) over any `travel_m` of walking: a loop turns 360."""
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(step)]
    at = np.arange(0.0, s[-1], 0.1)
    keep = np.r_[True, np.diff(s) > 0]
    p = np.stack([np.interp(at, s[keep], xy[keep, i]) for i in range(2)], axis=1)
    heading = np.unwrap(np.arctan2(*np.diff(p, axis=0).T[::-1]))
    k = int(travel_m / 0.1)
    return float(np.degrees(np.abs(heading[k:] - heading[:-k]).max()))


def test_both_walk_the_route_and_come_back(capture):
    w, s = capture.wearer, capture.second
    reached = [np.linalg.norm(w.pelvis[:, :2] - p[:2], axis=1).min() for p in ROUTE]
    assert max(reached) < 0.5
    # both end where they started, facing the marker direction
    for p in (w, s):
        assert np.linalg.norm(p.pelvis[-1, :2] - p.pelvis[0, :2]) < 0.1, p.name
        assert abs((p.yaw[-1] - START_YAW + np.pi) % (2 * np.pi) - np.pi) < np.radians(3), p.name
    walking = (capture.times_s > capture.events["walk"][0] + 3) & (capture.times_s < capture.events["side_by_side"][0])
    ahead = np.linalg.norm(s.pelvis[walking, :2] - w.pelvis[walking, :2], axis=1)
    assert 1.5 < np.median(ahead) < 5.5


def test_paths_follow_the_route_without_loops(capture):
    poly = np.vstack([START_XY, ROUTE[:, :2], START_XY])
    t = capture.times_s
    beside = (t > capture.events["side_by_side"][0] - 3) & (t < capture.events["side_by_side"][1] + 3)
    w, s = capture.wearer, capture.second
    assert distance_to_polyline(w.pelvis[:, :2], poly).max() < 0.3
    assert distance_to_polyline(s.pelvis[~beside, :2], poly).max() < 0.3
    assert distance_to_polyline(s.pelvis[beside, :2], poly).max() < 1.3  # beside the wearer, or stepped aside
    for p in (w, s):
        # 90 degree corners and turns in place, never a loop
        assert largest_turn_per_travel(p.pelvis[:, :2], 1.5) < 200, p.name


def stable_feet(verts: dict[str, np.ndarray], every: int = 5) -> dict[str, np.ndarray]:
    """The paper's stable-foot rule at the LiDAR's 20 Hz: a foot whose vertices moved less than 2 cm since the
    last frame, and less than the other foot's (frames 1.. of the subsampled sequence)."""
    v = {side: x[::every] for side, x in verts.items()}
    moved = {side: np.linalg.norm(np.diff(x, axis=0), axis=2).mean(axis=1) for side, x in v.items()}
    return {"left": (moved["left"] < 0.02) & (moved["left"] < moved["right"]),
            "right": (moved["right"] < 0.02) & (moved["right"] < moved["left"])}


def check_stable_feet_on_ground(verts, ground, label: str) -> dict:
    """Stable feet within 2 cm of the ground are on it within 1 cm; standing soles never slide."""
    stable = stable_feet(verts)
    worst = {}
    for side, x in verts.items():
        low = (x[..., 2] - ground(x)).min(axis=1)[::5][1:]
        near = stable[side] & (low < 0.02)
        assert near.sum() > 20, f"{label} {side}: too few stable frames"
        worst[side] = float(np.abs(low[near]).max())
        assert worst[side] <= 0.01, f"{label} {side} stable foot {worst[side]:.3f} m off the ground"
    return worst


def stance_slips(person, verts) -> list[float]:
    """Per stance (the person's contact flags): how far the sole vertex it stands on slides, summed over the
    stance (the lowest vertex of each frame, compared with itself in the frame before)."""
    slips = []
    for i, side in enumerate(("left", "right")):
        x = verts[side]
        lowest = x[..., 2].argmin(axis=1)
        rows = np.arange(1, len(x))
        step = np.linalg.norm(x[rows, lowest[1:], :2] - x[rows - 1, lowest[1:], :2], axis=1)
        on = person.contact[1:, i] & person.contact[:-1, i]
        edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
        slips += [float(step[a:b].sum()) for a, b in zip(edges[0::2], edges[1::2])]
    return slips


def test_stable_feet_touch_the_ground_and_do_not_slip(capture, body):
    for person in (capture.wearer, capture.second):
        verts = foot_vertices(body, person)
        check_stable_feet_on_ground(verts, lambda x: floor_height(x[..., 0], x[..., 1]), person.name)
        slips = stance_slips(person, verts)
        assert len(slips) > 20
        assert max(slips) < 0.01, f"{person.name}: a standing foot slides {max(slips):.3f} m"


MIN_PELVIS_GAP_M = 0.5  # the script has no handshake or ball pass: the two bodies never come closer than this


def pelvis_gap(capture) -> np.ndarray:
    """Horizontal pelvis-to-pelvis distance of the two people, per frame."""
    return np.linalg.norm(capture.wearer.pelvis[:, :2] - capture.second.pelvis[:, :2], axis=1)


def test_the_two_never_walk_through_each_other(capture):
    gap = pelvis_gap(capture)
    assert gap.min() >= MIN_PELVIS_GAP_M, f"pelvises {gap.min():.2f} m apart at {capture.times_s[gap.argmin()]:.2f} s"


def test_an_out_and_back_route_passes_side_by_side(body):
    """A U-turn at the end of a straight corridor: the leader comes back past the wearer, one on each side."""
    cap = script_capture(np.array([[8.0, 0.0, 0.0]]), lambda x, y: np.zeros_like(np.asarray(x, float)),
                         (0.0, 0.0), 0.0, 30.0, seed=2, body=body)
    reached = np.linalg.norm(cap.wearer.pelvis[:, :2] - [8.0, 0.0], axis=1).min()
    assert reached < 0.5
    gap = pelvis_gap(cap)
    assert gap.min() >= MIN_PELVIS_GAP_M, f"pelvises {gap.min():.2f} m apart at {cap.times_s[gap.argmin()]:.2f} s"


STAIRS_FROM_X, STAIRS_RISERS = 4.0, 6


def stairs_floor(x, y):
    """Flat, then a straight flight of the scenes' risers and treads up along +X, then a landing."""
    x = np.asarray(x, float)
    return RISER_M * np.clip(np.floor((x - STAIRS_FROM_X) / TREAD_M) + 1, 0, STAIRS_RISERS)


def test_feet_land_on_the_treads_of_stairs(body):
    top_x = STAIRS_FROM_X + STAIRS_RISERS * TREAD_M + 1.5
    route = np.array([[top_x, 0.0, STAIRS_RISERS * RISER_M], [0.0, 0.0, 0.0]])
    cap = script_capture(route, stairs_floor, (0.0, 0.0), 0.0, 30.0, seed=3, body=body)
    w = cap.wearer
    assert w.pelvis[:, 2].max() - w.pelvis[0, 2] > 0.8 * STAIRS_RISERS * RISER_M  # it climbed
    for person in (cap.wearer, cap.second):
        verts = foot_vertices(body, person)
        ground = lambda x: stairs_floor(x[..., 0], x[..., 1])  # noqa: E731
        check_stable_feet_on_ground(verts, ground, person.name)
        for side, x in verts.items():
            # no sole vertex in a riser or under a tread
            assert (x[..., 2] - ground(x)).min() > -0.005, f"{person.name} {side} foot inside the stairs"
        assert max(stance_slips(person, verts)) < 0.01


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


def scene_inside_depth(scene):
    """points (P, 3) -> how far each is inside the scene (> 0 inside): the offset from the closest surface point
    against that face's outward normal (floors face up, so under a floor is inside)."""
    import open3d as o3d
    rays = o3d.t.geometry.RaycastingScene()
    rays.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                       o3d.core.Tensor(scene.faces.astype(np.uint32)))
    normals = scene.face_normals()

    def depth(points):
        found = rays.compute_closest_points(o3d.core.Tensor(np.asarray(points, np.float32)))
        closest = found["points"].numpy().astype(float)
        face = found["primitive_ids"].numpy().astype(np.int64)
        return -((points - closest) * normals[face]).sum(axis=1)

    return depth


@functools.lru_cache(maxsize=None)
def scene_motion(name: str, body):
    """The script of a 24 s capture of a scene (made once for the tests below)."""
    from hisc4d.sim.capture import _script_within, scene_floor
    scene = make_scene(name, 0)
    return scene, _script_within(scene, scene_floor(scene), 24.0, 0, body)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_no_body_inside_any_scene(name, body):
    """Short captures of every scene: no vertex of either body inside a wall, furniture, stairs or under the
    floor (feet may touch it: 5 mm), and no pelvis closer than 0.3 m to a wall."""
    import open3d as o3d
    scene, motion = scene_motion(name, body)
    depth = scene_inside_depth(scene)
    walls = o3d.t.geometry.RaycastingScene()
    wall_faces = scene.faces[scene.label_mask("wall", "marker")]
    walls.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                        o3d.core.Tensor(wall_faces.astype(np.uint32)))
    frames = np.arange(0, len(motion.times_s), 25)
    for person in (motion.wearer, motion.second):
        with torch.no_grad():
            v = body(torch.as_tensor(person.poses[frames], dtype=torch.float32),
                     torch.as_tensor(person.betas, dtype=torch.float32),
                     torch.as_tensor(person.trans[frames], dtype=torch.float32)).vertices.numpy().astype(float)
        inside = depth(v.reshape(-1, 3)).reshape(v.shape[:2])
        worst = np.unravel_index(inside.argmax(), inside.shape)
        assert inside.max() < 0.005, (f"{name}: {person.name} vertex {worst[1]} {inside.max():.3f} m inside the "
                                      f"scene at {motion.times_s[frames[worst[0]]]:.2f} s")
        gap = walls.compute_distance(o3d.core.Tensor(person.pelvis.astype(np.float32))).numpy()
        assert gap.min() > 0.3, f"{name}: {person.name} pelvis {gap.min():.2f} m from a wall"


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_the_two_keep_apart_in_every_scene(name, body):
    _, motion = scene_motion(name, body)
    apart = pelvis_gap(motion)
    assert apart.min() >= MIN_PELVIS_GAP_M, (f"{name}: pelvises {apart.min():.2f} m apart at "
                                             f"{motion.times_s[apart.argmin()]:.2f} s")
