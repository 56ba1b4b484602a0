"""Each loss of the optimizer on a constructed case: a known value and the direction its gradient moves things."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from hisc4d.optim import physical, scene, self_terms, smooth
from hisc4d.optim.lidar_view import nearest_in_frame, pack, visible_at_lidar_resolution, visible_from_the_sensor
from hisc4d.optim.scene_field import SceneField
from hisc4d.optim.synthetic import floor_mesh

torch.set_default_dtype(torch.float64)


def leaf(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, float)).clone().requires_grad_()


def rot_z(a: float) -> torch.Tensor:
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def floor() -> SceneField:
    mesh = floor_mesh(3.0)
    return SceneField.build(mesh.vertices, mesh.faces, np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 1.0]),
                            voxel=0.02, block=8)


def test_translation_smoothness_is_the_mean_squared_acceleration():
    t = leaf(np.zeros((5, 3)))
    with torch.no_grad():
        t[2, 2] = 0.01
    value = smooth.translation_smoothness(t)
    assert value.item() == pytest.approx((0.01 ** 2 + 0.02 ** 2 + 0.01 ** 2) / 3)
    value.backward()
    assert t.grad[2, 2] > 0 and t.grad[1, 2] < 0  # descent lowers the bump and lifts its neighbours
    steady = torch.arange(6.0)[:, None] * torch.tensor([0.05, 0.02, 0.0])
    assert smooth.translation_smoothness(steady).item() == pytest.approx(0.0, abs=1e-20)


def test_rotation_smoothness_of_a_steady_turn():
    a = 0.1
    r = torch.stack([rot_z(a * i) for i in range(6)])
    assert smooth.rotation_smoothness(r).item() == pytest.approx(2 * (1 - math.cos(a)))
    assert smooth.rotation_smoothness(r).item() == pytest.approx(a * a, rel=0.01)


def test_pose_smoothness_of_a_steady_swing():
    step = torch.zeros(69)
    step[3 * 3] = 0.05
    theta = leaf(torch.arange(4.0)[:, None] * step)
    value = smooth.pose_smoothness(theta)
    assert value.item() == pytest.approx(0.05 ** 2)
    value.backward()
    assert theta.grad[0, 9] < 0 and theta.grad[3, 9] > 0  # descent pulls the ends together


def test_joint_smoothness_ignores_the_pelvis_motion():
    rel = torch.randn(24, 3)
    pelvis = torch.arange(5.0)[:, None] ** 2 * torch.tensor([0.1, 0.0, 0.0])  # accelerating
    joints = rel[None] + pelvis[:, None]
    assert smooth.joint_smoothness(joints).item() == pytest.approx(0.0, abs=1e-20)
    j = leaf(joints.detach())
    with torch.no_grad():
        j[2, 7, 1] += 0.02  # one joint kicks in one frame
    value = smooth.joint_smoothness(j)
    assert value.item() == pytest.approx((0.02 ** 2 + 0.04 ** 2 + 0.02 ** 2) / 3)
    value.backward()
    assert j.grad[2, 7, 1] > 0


def _foot(n_frames: int, step: np.ndarray) -> torch.Tensor:
    base = np.random.default_rng(0).normal(0, 0.03, (10, 3))
    return torch.as_tensor(base[None] + np.arange(n_frames)[:, None, None] * step)


def test_stable_feet():
    still, walking = _foot(4, np.zeros(3)), _foot(4, np.array([0.05, 0, 0]))
    assert self_terms.stable_feet(still, walking).tolist() == [[True, False]] * 4
    slow, slower = _foot(4, np.array([0.015, 0, 0])), _foot(4, np.array([0.01, 0, 0]))
    assert self_terms.stable_feet(slow, slower).tolist() == [[False, True]] * 4
    fast = _foot(4, np.array([0.03, 0, 0]))
    assert not self_terms.stable_feet(fast, walking).any()


def test_foot_sliding_is_the_stable_foots_step_length():
    left = leaf(_foot(5, np.array([0.01, 0, 0])))
    right = _foot(5, np.array([0.2, 0, 0]))
    stable = self_terms.stable_feet(left.detach(), right)
    value = self_terms.foot_sliding(left, right, stable)
    assert value.item() == pytest.approx(0.01, rel=1e-6)
    value.backward()
    assert left.grad[-1, :, 0].sum() > 0 and left.grad[0, :, 0].sum() < 0  # descent pulls the steps shorter


def test_pose_prior_fades_with_iterations():
    imu = torch.zeros(3, 69)
    theta = leaf(imu.clone())
    with torch.no_grad():
        theta[:, 5] = 0.1
    first = self_terms.pose_prior(theta, imu, 1)
    assert first.item() == pytest.approx(0.01)
    assert self_terms.pose_prior(theta, imu, 4).item() == pytest.approx(0.0025)
    first.backward()
    assert (theta.grad[:, 5] > 0).all()


def _plane_region(z: float = 0.0):
    g = np.stack(np.meshgrid(np.linspace(-0.1, 0.1, 11), np.linspace(-0.1, 0.1, 11)), -1).reshape(-1, 2)
    return np.c_[g, np.full(len(g), z)]


def test_self_penetration_depth_behind_the_other_region():
    b = _plane_region()
    verts = leaf(np.vstack([b, [[0.0, 0.0, -0.01], [0.05, 0.05, 0.02]]])[None].repeat(2, 0))
    normals = torch.zeros_like(verts)
    normals[..., 2] = 1.0
    pairs = [(torch.tensor([121, 122]), torch.arange(121))]
    value = self_terms.self_penetration(verts, normals, self_terms.penetration_partners(verts, pairs))
    assert value.item() == pytest.approx(0.01)  # only the vertex 1 cm behind region B, in both frames, / k
    value.backward()
    assert (verts.grad[:, 121, 2] < 0).all()  # descent pushes it out along the normal
    assert (verts.grad[:, 122] == 0).all()


def test_self_penetration_counts_only_the_depth_beyond_the_suits_pose():
    b = _plane_region()
    verts = leaf(np.vstack([b, [[0.0, 0.0, -0.01], [0.05, 0.05, -0.005]]])[None].repeat(2, 0))
    normals = torch.zeros_like(verts)
    normals[..., 2] = 1.0
    partners = self_terms.penetration_partners(verts, [(torch.tensor([121, 122]), torch.arange(121))])
    suit = verts.detach().clone()
    suit[:, 121, 2], suit[:, 122, 2] = -0.006, -0.02  # vertex 121 was 6 mm in, vertex 122 deeper than now
    allowed = torch.relu(self_terms.penetration_depth(suit, normals, partners))
    assert allowed.tolist() == pytest.approx([0.006, 0.02] * 2)
    value = self_terms.self_penetration(verts, normals, partners, allowed)
    assert value.item() == pytest.approx(0.004)  # the 4 mm vertex 121 sank further, in both frames, / k
    value.backward()
    assert (verts.grad[:, 121, 2] < 0).all()
    assert (verts.grad[:, 122] == 0).all()


def test_scene_field_on_a_floor(floor):
    x = torch.tensor([[0.13, -0.27, 0.0137], [0.5, 0.5, -0.031], [-0.9, 0.2, 0.8], [0.0, 0.0, -0.4]])
    assert torch.allclose(floor.signed_distance(x), x[:, 2], atol=1e-5)
    assert floor.fine_blocks > 0


def test_scene_field_gradient_is_that_of_its_interpolation():
    import open3d as o3d
    box = o3d.geometry.TriangleMesh.create_box(0.5, 0.5, 0.5).translate((-0.25, -0.25, -0.25))
    field = SceneField.build(np.asarray(box.vertices), np.asarray(box.triangles), np.full(3, -0.6), np.full(3, 0.6),
                             voxel=0.02, block=8, band=0.05)
    rng = np.random.default_rng(1)
    # inside fine voxels (so +-h stays in one cell), near the box's faces and edges and far from it (coarse nodes)
    cells = rng.integers(0, 56, (300, 3))
    x = leaf(field.origin.double().numpy() + (cells + 0.5 + rng.uniform(-0.3, 0.3, (300, 3))) * 0.02)
    field.signed_distance(x).sum().backward()
    h = 1e-6
    with torch.no_grad():
        numeric = torch.stack([(field.signed_distance(x + h * e) - field.signed_distance(x - h * e)) / (2 * h)
                               for e in torch.eye(3)], -1)
    assert torch.allclose(x.grad, numeric, atol=1e-4)
    assert 0 < field.fine_blocks < int(np.prod(field.blocks))  # both kinds of node were looked at


def test_scene_collision_pushes_a_vertex_out_of_the_floor(floor):
    v = leaf([[[0.1, 0.2, -0.01], [0.3, 0.1, 0.05]]])
    value = scene.scene_collision(floor.signed_distance(v))
    assert value.item() == pytest.approx(0.01, abs=1e-5)
    value.backward()
    assert v.grad[0, 0, 2] < 0 and abs(v.grad[0, 0, 0]) < 1e-6  # up, along the normal
    assert (v.grad[0, 1] == 0).all()


def test_scene_collision_ignores_penetrations_within_the_meshs_tolerance(floor):
    v = leaf([[[0.1, 0.2, -0.03], [0.3, 0.1, -0.01]]])
    value = scene.scene_collision(floor.signed_distance(v), tolerance=0.02)
    assert value.item() == pytest.approx(0.01, abs=1e-5)  # only the 1 cm beyond the tolerance of the deeper one
    value.backward()
    assert v.grad[0, 0, 2] < 0 and (v.grad[0, 1] == 0).all()


def test_scene_collision_of_the_vertices_near_the_scene_equals_the_whole_sum(floor):
    v = leaf([[[0.1, 0.2, -0.01], [0.3, 0.1, 0.5]], [[0.1, 0.2, -0.03], [0.3, 0.1, 0.6]]])
    whole = scene.scene_collision(floor.signed_distance(v))
    near = scene.scene_collision(floor.signed_distance(v[:, 0]), frames=2)  # only the vertices by the floor
    assert whole.item() == pytest.approx(0.02, abs=1e-5) and near.item() == pytest.approx(whole.item(), abs=1e-7)


def test_foot_contact_pulls_the_stable_foot_down(floor):
    left = leaf(np.array([[[0.1, 0.1, 0.03], [0.15, 0.1, 0.03]]] * 3))
    right = leaf(np.array([[[0.1, 0.4, 0.2], [0.15, 0.4, 0.2]]] * 3))
    stable = torch.tensor([[True, False]] * 3)
    value = scene.foot_contact(floor.signed_distance(left), floor.signed_distance(right), stable)
    assert value.item() == pytest.approx(0.03 ** 2, rel=1e-3)
    value.backward()
    assert (left.grad[..., 2] > 0).all() and (right.grad == 0).all()


def test_lidar_head_consistency():
    rot = torch.stack([rot_z(0.3)] * 2)
    t_hl = torch.tensor([0.0, 0.0, -0.22])
    lidar = torch.tensor([[1.0, 2.0, 1.92], [1.1, 2.0, 1.92]])
    head = leaf([[1.0, 2.0, 1.70], [1.1, 2.0, 1.67]])
    value = physical.lidar_head(lidar, rot, head, t_hl)
    assert value.item() == pytest.approx(0.03 / 2, abs=1e-5)
    value.backward()
    assert head.grad[1, 2] < 0 and abs(head.grad[0]).max() < 1e-3


def test_vertices_to_points_is_one_sided():
    visible = leaf([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]])
    points = torch.tensor([[[0.0, 0.0, 0.02], [0.1, 0.0, 0.02], [3.0, 0.0, 0.0]]])  # the last: a ball far away
    vmask, pmask = torch.ones(1, 2, dtype=torch.bool), torch.ones(1, 3, dtype=torch.bool)
    idx, ok = nearest_in_frame(visible, vmask, points, pmask)
    assert idx.tolist() == [[0, 1]]
    target = points.gather(1, idx[..., None].expand(-1, -1, 3))
    value = physical.vertices_to_points(visible, ok, target)
    assert value.item() == pytest.approx(0.02 ** 2)
    value.backward()
    assert (visible.grad[..., 2] < 0).all()  # towards the points


def test_points_to_mesh_caps_far_points():
    points = torch.tensor([[[0.0, 0.0, 0.05], [2.0, 0.0, 0.0]]])
    verts = leaf([[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]])
    pmask, vmask = torch.ones(1, 2, dtype=torch.bool), torch.ones(1, 2, dtype=torch.bool)
    idx, ok = nearest_in_frame(points, pmask, verts, vmask)
    nearest = verts.gather(1, idx[..., None].expand(-1, -1, 3))
    value = physical.points_to_mesh(points, ok, nearest, 0.15)
    assert value.item() == pytest.approx((0.05 ** 2 + 0.15) / 2)
    value.backward()
    assert verts.grad[0, 0, 2] < 0 and (verts.grad[0, 1] == 0).all()  # the far point pulls nothing


def test_nearest_stays_in_its_frame():
    q = torch.tensor([[[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]])
    t = torch.tensor([[[5.0, 0.0, 0.0], [0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    tmask = torch.tensor([[True, False], [True, True]])
    idx, ok = nearest_in_frame(q, torch.ones(2, 1, dtype=torch.bool), t, tmask)
    assert idx.tolist() == [[0], [1]] and ok.all()
    idx, ok = nearest_in_frame(q, torch.ones(2, 1, dtype=torch.bool), t, torch.tensor([[False, False], [True, True]]))
    assert ok.tolist() == [[False], [True]]


def test_visible_vertices_face_the_sensor_one_per_cell():
    import open3d as o3d
    sphere = o3d.geometry.TriangleMesh.create_sphere(0.3, resolution=60)
    sphere.compute_vertex_normals()
    v = np.asarray(sphere.vertices)[None] + [4.0, 0.0, 0.0]
    n = np.asarray(sphere.vertex_normals)[None]
    pose = np.eye(4)[None]
    (idx,) = visible_at_lidar_resolution(v, n, pose, 1024, 128, 45.0)
    seen = v[0, idx]
    assert (seen[:, 0] < 4.0 + 1e-9).all()  # the near half only
    # one vertex per cell: about (angular size / resolution)^2 cells, far fewer than the vertices facing us
    cells = (2 * np.arcsin(0.3 / 4.0) / (2 * np.pi / 1024)) * (2 * np.arcsin(0.3 / 4.0) / np.radians(45.0 / 127))
    assert 0.4 * cells < len(idx) < 1.1 * cells
    az = np.arctan2(seen[:, 1], seen[:, 0])
    el = np.arcsin(seen[:, 2] / np.linalg.norm(seen, axis=1))
    keys = np.round(az / (2 * np.pi / 1024)) * 1000 + np.round((el + np.radians(22.5)) / np.radians(45.0 / 127))
    assert len(np.unique(keys)) == len(keys)


def test_a_body_part_hidden_behind_another_is_not_visible_at_close_range():
    """The second person 1 m away, an arm (a small dense sphere) behind its torso (a coarse one): the z-buffer of
    the vertices lets the arm through (the torso's vertices lie farther apart than the beams' cells), so L_v2p
    pulled unseen vertices onto the seen points (the demo's frames 280-345: 80 mm off, global MPJPE 60 -> 78 mm
    where Baseline 2 had it). Hidden Point Removal keeps only the front."""
    import open3d as o3d
    torso = o3d.geometry.TriangleMesh.create_sphere(0.2, resolution=12)
    arm = o3d.geometry.TriangleMesh.create_sphere(0.05, resolution=30).translate((0.3, 0.0, 0.0))
    body = torso + arm
    body.compute_vertex_normals()
    v = np.asarray(body.vertices)[None] + [1.0, 0.0, 0.0]
    n = np.asarray(body.vertex_normals)[None]
    behind = np.arange(len(v[0])) >= len(torso.vertices)
    pose = np.eye(4)[None]
    (zbuffer,) = visible_at_lidar_resolution(v, n, pose, 1024, 128, 45.0)
    assert behind[zbuffer].sum() > 10  # the defect the HPR below removes
    beams = np.linspace(-22.0, 20.5, 128)
    (seen,) = visible_from_the_sensor(v, pose, beams, 1024, np.array([True]))
    assert behind[seen].sum() == 0 and (~behind[seen]).sum() > 20
    assert (v[0, seen, 0] < 1.0 + 1e-9).all()  # the torso's near half
    (none,) = visible_from_the_sensor(v, pose, beams, 1024, np.array([False]))
    assert len(none) == 0  # a frame without points needs no visible set


def test_pack_caps_and_pads():
    rng = np.random.default_rng(0)
    a, mask = pack([np.ones((5, 3)), np.zeros((0, 3)), np.ones((2, 3))], 3, rng, width=3)
    assert a.shape == (3, 3, 3) and mask.sum(1).tolist() == [3, 0, 2]
