"""Every metric against values computed by hand on small constructed cases."""

from __future__ import annotations

import numpy as np
import pytest

from hisc4d.metrics import (
    acc,
    align_rigid,
    ate,
    cd_foot,
    cd_v2p,
    fse,
    gle,
    l_coll,
    map_to_scene_distance,
    mpjpe,
    per_vertex_error,
    stable_feet,
    sync_error,
    visible_vertices,
)
from hisc4d.sync.clock import ClockModel

# Two "feet" of two vertices each: left = 0, 1; right = 2, 3.
LEFT, RIGHT = np.array([0, 1]), np.array([2, 3])


def feet_sequence():
    """Three frames. Frame 1: the left foot moves 1 cm, the right 5 cm -> left stable. Frame 2: the left moves 3 cm
    (too much), the right 0.4 cm -> right stable."""
    f0 = np.array([[0.0, 0, 0.01], [0.1, 0, 0.03], [0, 0.3, 0.10], [0.1, 0.3, 0.10]])
    f1 = f0 + np.array([[0.01, 0, 0]] * 2 + [[0.05, 0, 0]] * 2)
    f2 = f1 + np.array([[0.03, 0, 0]] * 2 + [[0.0, 0.004, 0]] * 2)
    return np.stack([f0, f1, f2])


def test_stable_feet_follow_the_two_centimetre_rule():
    s = stable_feet(feet_sequence(), LEFT, RIGHT)
    assert s.tolist() == [[False, False], [True, False], [False, True]]


def test_stable_feet_need_less_movement_than_the_other_foot():
    v = feet_sequence()
    v[1, 2:] = v[0, 2:] + [0.01, 0, 0]  # both feet moved 1 cm: neither is the less moving one
    assert stable_feet(v, LEFT, RIGHT)[1].tolist() == [False, False]


def test_cd_foot_by_hand():
    v = feet_sequence()
    ground = np.array([[x, y, 0.0] for x in np.arange(-1, 1.001, 0.005) for y in (0.0, 0.3)])
    # frame 1: left foot heights 0.01 and 0.03 over points right below (x on the 5 mm grid) -> mean 0.02
    # frame 2: right foot at 0.10, 0.10; y = 0.304 is 4 mm off the ground line y = 0.3 -> sqrt(0.1^2 + 0.004^2)
    right = np.hypot(0.10, 0.004)
    assert cd_foot(v, LEFT, RIGHT, ground) == pytest.approx((0.02 + right) / 2, abs=1e-9)
    sq = ((0.01 ** 2 + 0.03 ** 2) / 2 + right ** 2) / 2
    assert cd_foot(v, LEFT, RIGHT, ground, squared=True) == pytest.approx(sq, abs=1e-12)


def test_fse_by_hand():
    # frame 1: the left foot's mean moved 1 cm; frame 2: the right foot's 0.4 cm
    assert fse(feet_sequence(), LEFT, RIGHT) == pytest.approx((0.01 + 0.004) / 2)


def test_fse_and_cd_foot_without_a_stable_foot_are_nan():
    v = np.stack([np.zeros((4, 3)), np.ones((4, 3))])  # both feet moved 1.7 m
    assert np.isnan(fse(v, LEFT, RIGHT))
    assert np.isnan(cd_foot(v, LEFT, RIGHT, np.zeros((1, 3))))


def test_acc_by_hand():
    dt = 0.05
    t = np.array([[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [6, 0, 0], [6, 0, 0]])  # second differences 1, 1, -3
    assert acc(t, dt) == pytest.approx((1 + 1 + 3) / (3 * dt ** 2))
    assert acc(t, dt, squared=True) == pytest.approx((1 + 1 + 9) / (3 * dt ** 2))
    uniform = np.outer(np.arange(10.0), [0.3, -0.1, 0.2])
    assert acc(uniform, dt) == pytest.approx(0.0, abs=1e-9)


def test_acc_of_a_parabola_is_its_acceleration():
    dt = 0.05
    t = np.arange(40) * dt
    pos = np.column_stack([t, 0 * t, -0.5 * 9.81 * t ** 2])
    assert acc(pos, dt) == pytest.approx(9.81, rel=1e-9)


def test_gle_by_hand():
    v = np.zeros((5, 4, 3))
    v[-1] += [0.03, 0.04, 0.0]  # the feet end 5 cm from where they began
    v[2] += 10.0  # the middle of the walk does not matter
    feet = np.arange(4)
    assert gle(v, feet) == pytest.approx(0.05)
    assert gle(v, feet, squared=True) == pytest.approx(0.0025)


def unit_floor():
    """A 2 m x 2 m floor at z = 0, normal +z (two triangles)."""
    verts = np.array([[-1.0, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return verts, faces


def test_l_coll_by_hand():
    verts, faces = unit_floor()
    body = np.array([
        [[0.0, 0, -0.02], [0.5, 0, -0.01], [0.2, 0.2, 0.3]],   # 2 cm + 1 cm under the floor, one above
        [[0.0, 0, 0.05], [0.1, 0, 0.0], [0.3, 0.1, 0.3]],      # nothing under it
    ])
    assert l_coll(body, verts, faces) == pytest.approx((0.03 + 0.0) / 2, abs=1e-6)


def test_cd_v2p_by_hand():
    visible = np.array([[0.0, 0, 0], [1, 0, 0]])
    points = np.array([[0.0, 0, 0.1], [1, 0.2, 0], [5, 5, 5]])
    assert cd_v2p(visible, points) == pytest.approx((0.1 + 0.2) / 2)
    assert cd_v2p(visible, points, squared=True) == pytest.approx((0.01 + 0.04) / 2)


def test_visible_vertices_keep_the_near_side_inside_the_field_of_view():
    # a sphere 5 m ahead, and a point 5 m ahead but far above the beams
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    sphere = np.array([5.0, 0, 0]) + 0.3 * d
    v = np.vstack([sphere, [[5.0, 0, 5.0]]])
    alt = np.linspace(-22.5, 22.5, 128)
    idx = visible_vertices(v, alt, 1024)
    assert len(v) - 1 not in idx                      # outside the vertical field of view
    assert (v[idx, 0] < 5.0 + 0.05).all()             # only the near half of the sphere
    # one vertex per range-image pixel
    p = v[idx]
    row = np.abs(np.degrees(np.arcsin(p[:, 2] / np.linalg.norm(p, axis=1)))[:, None] - alt).argmin(1)
    col = np.floor((np.arctan2(p[:, 1], p[:, 0]) % (2 * np.pi)) / (2 * np.pi) * 1024).astype(int)
    assert len(set(zip(row, col))) == len(idx)


def test_a_body_outside_the_beams_has_no_visible_vertex():
    rng = np.random.default_rng(1)
    above = np.array([2.0, 0, 5.0]) + 0.3 * rng.normal(size=(500, 3))  # 68 degrees up: over the 22.5 of the beams
    idx = visible_vertices(above, np.linspace(-22.5, 22.5, 128), 1024)
    assert idx.dtype.kind == "i" and len(idx) == 0


def test_map_to_scene_distance_by_hand():
    verts, faces = unit_floor()
    pts = np.array([[0.0, 0, 0.02], [0.5, 0.5, -0.04], [0.2, 0.1, 0.0]])
    assert map_to_scene_distance(pts, verts, faces) == pytest.approx((0.02 + 0.04 + 0.0) / 3, abs=1e-6)


def test_ate_by_hand_and_after_alignment():
    truth = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    noisy = truth + np.array([[0.0, 0, 0.1], [0, 0, -0.1], [0, 0, 0.1], [0, 0, -0.1]])
    assert ate(noisy, truth, align=False) == pytest.approx(0.1)
    c, s = np.cos(0.7), np.sin(0.7)
    r = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    moved = noisy @ r.T + [3.0, -2, 1]
    assert ate(moved, truth) == pytest.approx(0.1, abs=1e-9)
    rr, tt = align_rigid(truth @ r.T + [3.0, -2, 1], truth)
    assert np.allclose(rr, r.T) and np.allclose((truth @ r.T + [3.0, -2, 1]) @ rr.T + tt, truth)


def test_mpjpe_and_per_vertex_error_by_hand():
    truth = np.zeros((2, 3, 3))
    est = truth.copy()
    est[0, 0] = [0.03, 0.04, 0]   # 5 cm
    est[1, 2] = [0, 0, 0.1]       # 10 cm
    assert mpjpe(est, truth) == pytest.approx(0.15 / 6)
    assert per_vertex_error(est, truth) == pytest.approx(0.15 / 6)


def test_sync_error_by_hand():
    truth = ClockModel(2.0, 1.0001)
    est = ClockModel(2.001, 1.0)
    # at m = 0: 1 ms; at m = 100 s: 2.001 + 100 - (2 + 100.01) = -9 ms
    assert sync_error(est, truth, np.array([0.0, 40.0, 100.0])) == pytest.approx(0.009, abs=1e-12)


def test_cd_foot_against_a_mesh_equals_the_point_version_on_a_flat_floor():
    from hisc4d.metrics import mesh_distance

    verts, faces = unit_floor()
    v = feet_sequence()
    dense = np.array([[x, y, 0.0] for x in np.arange(-0.5, 0.5, 0.001) for y in (0.0, 0.3, 0.304)])
    assert cd_foot(v, LEFT, RIGHT, mesh_distance(verts, faces)) == pytest.approx(
        cd_foot(v, LEFT, RIGHT, dense), abs=1e-6)
