"""Procedural scenes: deterministic, the paper's sizes, a walkable route, real stairs, a marker before the start."""

import functools
import math
import time

import numpy as np
import open3d as o3d
import pytest

from hisc4d.errors import HiscError
from hisc4d.sim import scenes
from hisc4d.sim.scenes import (SCENE_NAMES, TARGET_FLOOR_AREA_M2, floor_height, make_scene, raycasting_scene,
                               top_view_png, write_ply)

SEED = 7


@functools.lru_cache(maxsize=None)
def scene_of(name, seed=SEED):
    return make_scene(name, seed)


@functools.lru_cache(maxsize=None)
def build_seconds(name):
    scene_of("lobby")  # pays the one-off imports (open3d, trimesh) before any timing
    began = time.perf_counter()
    make_scene(name, SEED + 100)
    return time.perf_counter() - began


def obstacle_scene(scene):
    """Everything a walker can bump into: not floor, not stairs, not the ceiling (headroom is its own check)."""
    keep = ~scene.walkable_mask & ~scene.label_mask("ceiling")
    rays = o3d.t.geometry.RaycastingScene()
    rays.add_triangles(o3d.core.Tensor(scene.vertices.astype(np.float32)),
                       o3d.core.Tensor(scene.faces[keep].astype(np.uint32)))
    return rays


def samples_along_route(route, spacing=0.2):
    """Points every spacing metres along each segment, z interpolated between its waypoints."""
    out = []
    for a, b in zip(route.points[:-1], route.points[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b[:2] - a[:2]) / spacing)))
        t = np.linspace(0, 1, n + 1)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_same_seed_same_scene_other_seed_other_scene(name):
    again = make_scene(name, SEED)
    first = scene_of(name)
    for field in ("vertices", "faces", "labels"):
        np.testing.assert_array_equal(getattr(first, field), getattr(again, field))
    np.testing.assert_array_equal(first.route.points, again.route.points)
    other = scene_of(name, SEED + 1)
    assert first.vertices.shape != other.vertices.shape or not np.array_equal(first.vertices, other.vertices)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_size_and_build_time(name):
    scene = scene_of(name)
    target = TARGET_FLOOR_AREA_M2[name]
    assert 0.75 * target <= scene.floor_area_m2 <= 1.25 * target
    assert len(scene.faces) < 1_500_000
    assert build_seconds(name) < 10.0


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_mesh_is_clean_and_floors_face_up(name):
    scene = scene_of(name)
    assert scene.vertices.dtype == np.float64 and scene.faces.dtype == np.int64
    assert np.all(np.isfinite(scene.vertices))
    assert scene.faces.min() >= 0 and scene.faces.max() < len(scene.vertices)
    assert len(scene.labels) == len(scene.faces) and scene.labels.max() < len(scenes.LABEL_NAMES)
    normals = scene.face_normals()
    walkable = scene.walkable_mask
    # Walkable faces are treads, floors and ground (up) or risers (vertical); none faces down.
    assert np.all(normals[walkable, 2] > -1e-9)
    flat_kinds = scene.label_mask("floor", "ground", "path")
    assert np.all(normals[flat_kinds, 2] > 0.95)
    assert np.all(normals[scene.label_mask("ceiling"), 2] < -0.99)
    assert np.all((normals[scene.label_mask("stairs"), 2] > 0.999) | (np.abs(normals[scene.label_mask("stairs"), 2])
                                                                       < 1e-9))


def test_boxes_face_outward():
    mesh = scenes._MeshBuilder()
    mesh.box((0, 0, 0), (1, 2, 3), "furniture", bottom=True)
    vertices, faces, _ = mesh.build()
    normals = scenes._unit_normals(vertices, faces)
    outward = vertices[faces].mean(axis=1) - np.array([0.5, 1.0, 1.5])
    assert len(faces) == 12 and np.all(np.einsum("ij,ij->i", normals, outward) > 0)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_route_is_on_the_floor_and_returns_to_start(name):
    scene = scene_of(name)
    route = scene.route
    assert len(route.segment_flags) == len(route.points) - 1
    assert set(route.segment_flags) <= {"walk", "slope", "stairs"}
    np.testing.assert_allclose(route.points[0], scene.start.position, atol=1e-9)
    np.testing.assert_allclose(route.points[-1], scene.start.position, atol=1e-9)
    np.testing.assert_allclose(floor_height(scene, route.points), route.points[:, 2], atol=0.02)
    # Between waypoints too: what a walker interpolates stays on the floor (stairs are stepped, not ramps).
    walked = [i for i, f in enumerate(route.segment_flags) if f != "stairs"]
    a, b = route.points[walked], route.points[np.array(walked) + 1]
    middle = 0.5 * (a + b)
    np.testing.assert_allclose(floor_height(scene, middle), middle[:, 2], atol=0.02)
    length = np.linalg.norm(np.diff(route.points, axis=0), axis=1).sum()
    assert length > 2.0 * math.sqrt(TARGET_FLOOR_AREA_M2[name])


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_route_keeps_clear_of_obstacles_with_headroom(name):
    scene = scene_of(name)
    samples = samples_along_route(scene.route)
    rays = obstacle_scene(scene)
    for height in (0.1, 0.5, 1.0, 1.5):  # 0.1 m catches curbs and low benches beside the path
        query = o3d.core.Tensor((samples + [0.0, 0.0, height]).astype(np.float32))
        distance = rays.compute_distance(query).numpy()
        # What lies under the walker's own floor (the storey below, foundations) is not in the way.
        nearest_z = rays.compute_closest_points(query)["points"].numpy()[:, 2]
        distance[nearest_z < samples[:, 2] - 0.01] = np.inf
        worst = int(np.argmin(distance))
        assert distance[worst] >= scenes.ROUTE_CLEARANCE_M - 1e-3, (height, samples[worst])
    up = np.zeros((len(scene.route.points), 6), np.float32)
    up[:, :3] = scene.route.points + [0, 0, 0.05]
    up[:, 5] = 1.0
    headroom = raycasting_scene(scene).cast_rays(o3d.core.Tensor(up))["t_hit"].numpy()
    assert headroom.min() > 2.0


def test_building_has_real_stairs_walked_up_and_down():
    scene = scene_of("building")
    route = scene.route
    stairs = np.array([f == "stairs" for f in route.segment_flags])
    rise = np.diff(route.points[:, 2])
    run = np.linalg.norm(np.diff(route.points[:, :2], axis=0), axis=1)
    # Tread-to-tread segments: one riser up or down, one tread along.
    inner = stairs & (np.abs(rise) > 1e-6) & (run < 0.4)
    assert inner.sum() > 60
    assert np.all((np.abs(rise[inner]) >= 0.15) & (np.abs(rise[inner]) <= 0.18))
    assert np.all((run[inner] >= 0.28) & (run[inner] <= 0.30))
    assert (rise[inner] > 0).sum() > 30 and (rise[inner] < 0).sum() > 30
    assert route.points[:, 2].max() >= 6.0 - 1e-6
    # The geometry itself: tread tops one riser apart.
    tread_z = np.unique(np.round(scene.vertices[scene.faces[scene.label_mask("stairs")]][:, :, 2], 4))
    steps = np.diff(tread_z)
    assert len(tread_z) > 30 and np.all((steps >= 0.15) & (steps <= 0.18))


@pytest.mark.parametrize("name", ("campus", "street"))
def test_outdoor_ground_is_uneven_and_sloped(name):
    scene = scene_of(name)
    ground = scene.vertices[scene.faces[scene.label_mask("ground", "path")]].reshape(-1, 3)
    assert np.ptp(ground[:, 2]) > 1.0
    assert "slope" in scene.route.segment_flags
    assert scene.label_mask("vegetation").any() and scene.label_mask("pole").any()


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_marker_is_a_vertical_plane_before_the_start(name):
    scene = scene_of(name)
    marker, start = scene.marker, scene.start
    assert abs(marker.normal[2]) < 1e-9 and abs(np.linalg.norm(marker.normal) - 1) < 1e-9
    assert marker.width_m >= 1.0
    ahead = np.dot(marker.point[:2] - start.position[:2], marker.normal[:2])
    assert -2.0 <= ahead <= -1.0
    facing = np.array([math.cos(start.yaw), math.sin(start.yaw)])
    assert np.dot(facing, -marker.normal[:2]) > 0.999
    # The mesh has the marker's face where it says, and the floor round the start is flat.
    normals = scene.face_normals()
    front = scene.label_mask("marker") & (np.einsum("ij,j->i", normals, marker.normal) > 0.999)
    face_points = scene.vertices[scene.faces[front]].reshape(-1, 3)
    assert np.allclose((face_points - marker.point) @ marker.normal, 0.0, atol=1e-9)
    assert np.ptp(face_points[:, 1 if abs(marker.normal[0]) > 0.5 else 0]) >= 1.0
    ring = start.position + np.array([[0.5 * math.cos(a), 0.5 * math.sin(a), 0.0] for a in np.linspace(0, 6, 12)])
    np.testing.assert_allclose(floor_height(scene, ring), start.position[2], atol=0.01)


def test_floor_height_is_nan_off_the_floor_and_finds_each_storey():
    scene = scene_of("building")
    assert np.isnan(floor_height(scene, [[-5.0, -5.0]])).all()
    storeys = floor_height(scene, [[20.0, 10.0, 0.0], [20.0, 10.0, 3.0], [20.0, 10.0, 6.0]])
    np.testing.assert_allclose(storeys, [0.0, 3.0, 6.0], atol=1e-5)
    assert floor_height(scene, np.array([20.0, 10.0])) == pytest.approx(6.0, abs=1e-5)


def test_unknown_scene_is_an_error():
    with pytest.raises(HiscError, match="unknown scene"):
        make_scene("moon", 0)


def test_ply_and_top_view(tmp_path):
    scene = scene_of("lobby")
    ply = tmp_path / "lobby.ply"
    write_ply(scene, ply)
    mesh = o3d.io.read_triangle_mesh(str(ply))
    np.testing.assert_allclose(np.asarray(mesh.vertices), scene.vertices)
    np.testing.assert_array_equal(np.asarray(mesh.triangles), scene.faces)
    body = ply.read_bytes()
    header_end = body.index(b"end_header\n") + len(b"end_header\n")
    faces = np.frombuffer(body[header_end + scene.vertices.nbytes:],
                          dtype=[("n", "u1"), ("v", "<i4", 3), ("label", "u1")])
    np.testing.assert_array_equal(faces["label"], scene.labels)
    png = tmp_path / "lobby.png"
    top_view_png(scene, png, extra_paths=[scene.route.points[:, :2] + 0.3])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
