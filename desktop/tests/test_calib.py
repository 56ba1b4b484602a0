"""Calibration: RANSAC planes, the choice of ground and marker, R_WL and the origin on a simulated capture against
its ground truth, R_WI, and every override of the config."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from hisc4d.calib.calibrate import (
    R_WI_PAPER,
    CalibConfig,
    calibrate,
    choose_ground,
    choose_marker,
)
from hisc4d.calib.planes import find_planes
from hisc4d.capture import open_capture
from hisc4d.capture.performer import AXIS_UNIT_M
from hisc4d.cli.main import main
from hisc4d.errors import HiscError
from hisc4d.mocap.bvh import forward_kinematics



@pytest.fixture(scope="module")
def sim_capture(sim_gym20) -> Path:
    return sim_gym20


@pytest.fixture(scope="module")
def capture(sim_capture):
    return open_capture(sim_capture)


@pytest.fixture(scope="module")
def calibration(capture):
    return calibrate(capture)


def room(rng, tilt: np.ndarray):
    """A floor 1.8 m below the sensor and a wall 2 m ahead, seen through the rotation `tilt`."""
    floor = np.column_stack([rng.uniform(-5, 5, 20000), rng.uniform(-5, 5, 20000), np.full(20000, -1.8)])
    wall = np.column_stack([np.full(8000, 2.0), rng.uniform(-3, 3, 8000), rng.uniform(-1.8, 1.0, 8000)])
    pts = np.vstack([floor, wall]) + rng.normal(0, 0.005, (28000, 3))
    return pts @ tilt.T


def test_find_planes_recovers_floor_and_wall():
    rng = np.random.default_rng(0)
    planes = find_planes(room(rng, np.eye(3)))
    normals = {tuple(np.round(np.abs(p.normal), 2)): p for p in planes[:2]}
    assert set(normals) == {(0.0, 0.0, 1.0), (1.0, 0.0, 0.0)}
    assert abs(abs(normals[(0.0, 0.0, 1.0)].offset) - 1.8) < 0.01
    assert abs(abs(normals[(1.0, 0.0, 0.0)].offset) - 2.0) < 0.01


def test_ground_and_marker_choice_on_a_tilted_sensor():
    rng = np.random.default_rng(1)
    c, s = np.cos(np.radians(45)), np.sin(np.radians(45))
    tilt = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # pitched forward-down as the helmet mount is
    planes = find_planes(room(rng, tilt.T))
    up = tilt.T @ np.array([0.0, 0, 1])
    ground = choose_ground(planes, up, 20.0)
    assert ground.normal @ up > 0.9999 and ground.offset == pytest.approx(1.8, abs=0.01)
    front = tilt.T @ np.array([1.0, 0, 0])
    marker = choose_marker(planes, ground.normal, front, 15.0)
    assert marker.normal @ front > 0.9999 and abs(marker.offset) == pytest.approx(2.0, abs=0.01)
    # a wall behind the wearer is no marker
    assert choose_marker(planes, ground.normal, -front, 15.0) is None


def gt_of(sim_capture):
    return np.load(sim_capture / "gt.npz")


def test_gravity_and_ground_height_against_the_simulation(sim_capture, calibration):
    gt = gt_of(sim_capture)
    sensor0 = gt["frame_world_T_lidar"][0]
    up_true = sensor0[:3, :3].T @ np.array([0.0, 0, 1])
    err_deg = np.degrees(np.arccos(np.clip(calibration.ground.normal @ up_true, -1, 1)))
    assert err_deg < 0.5
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(o3d.io.read_triangle_mesh(str(sim_capture / "scene.ply"))))
    down = o3d.core.Tensor([[*sensor0[:3, 3], 0, 0, -1]], dtype=o3d.core.Dtype.Float32)
    height = float(scene.cast_rays(down)["t_hit"].numpy()[0])
    assert abs(calibration.lidar_height_m - height) < 0.01
    assert calibration.sources == {"up_hint": "imu", "ground": "ransac", "marker": "ransac",
                                   "origin": "skeleton and mount"}


def test_world_axes_are_the_wearers_right_front_up(sim_capture, calibration):
    gt = gt_of(sim_capture)
    w_t_l = calibration.world_T_lidar0
    r = w_t_l[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-9) and np.linalg.det(r) == pytest.approx(1.0)
    w_from_sim = r @ gt["frame_world_T_lidar"][0][:3, :3].T
    assert w_from_sim[2] @ [0, 0, 1] > np.cos(np.radians(0.5))  # W's Z is up
    # the wearer faces the marker at the start: W's Y is the body's forward
    forward_sim = _pelvis_forward(gt, 0)
    assert w_from_sim[1] @ forward_sim > np.cos(np.radians(5))


def _pelvis_forward(gt, i):
    from scipy.spatial.transform import Rotation

    r = Rotation.from_rotvec(gt["wearer_poses"][i, :3]).as_matrix()
    f = r @ np.array([0.0, 0, 1])  # SMPL faces +Z in its own frame
    f[2] = 0
    return f / np.linalg.norm(f)


def test_origin_is_between_the_wearers_ankles(sim_capture, calibration):
    import torch

    from hisc4d.body.layer import BodyModel

    gt = gt_of(sim_capture)
    body = BodyModel.load()
    with torch.no_grad():
        out = body(torch.as_tensor(gt["wearer_poses"][:1]).float(), torch.as_tensor(gt["wearer_betas"]).float(),
                   torch.as_tensor(gt["wearer_trans"][:1]).float())
    ankles = out.joints[0, [7, 8]].numpy().mean(0)
    sim_T_l0 = gt["frame_world_T_lidar"][0]
    w_from_sim = calibration.world_T_lidar0 @ np.linalg.inv(sim_T_l0)
    ankles_w = w_from_sim[:3, :3] @ ankles + w_from_sim[:3, 3]
    assert np.linalg.norm(ankles_w[:2]) < 0.05  # horizontally at the origin
    assert 0.0 < ankles_w[2] < 0.15             # just above the ground


def test_suit_coordinates_map_into_w_at_the_feet(capture, calibration):
    assert np.array_equal(calibration.r_wi, R_WI_PAPER)
    m = capture.performers["wearer"]
    pose = forward_kinematics(m.bvh, slice(0, 1), scale=AXIS_UNIT_M)
    t = calibration.world_T_suit["wearer"]
    names = m.bvh.names
    feet = 0.5 * (pose.positions[0, names.index("LeftFoot")] + pose.positions[0, names.index("RightFoot")])
    head = pose.positions[0, names.index("Head")]
    feet_w, head_w = t[:3, :3] @ feet + t[:3, 3], t[:3, :3] @ head + t[:3, 3]
    assert np.linalg.norm(feet_w[:2]) < 0.02 and 0.0 < feet_w[2] < 0.15  # W's origin: the start's mean
    assert 1.4 < head_w[2] < 1.9 and np.linalg.norm(head_w[:2]) < 0.15  # standing upright over the feet


def test_config_overrides_every_choice(capture, calibration):
    g = calibration.ground
    cfg = CalibConfig(ground_plane=[*(-g.normal), -g.offset], marker_normal=list(-calibration.world_T_lidar0[0, :3]),
                      marker_axis="left", lidar_from_feet_m=[0.1, 0.2], r_wi=np.eye(3).tolist(), up_hint=[0, 0, 1])
    cal = calibrate(capture, cfg)
    assert cal.sources == {"up_hint": "config", "ground": "config", "marker": "config", "origin": "config"}
    # the plane given upside down is turned up: the sensor stays above the floor
    assert np.allclose(cal.world_T_lidar0[:3, 3], [0.1, 0.2, g.offset])
    assert np.allclose(cal.r_wi, np.eye(3))
    # a marker normal that points to the wearer's left, declared so, gives the same W
    assert np.allclose(cal.world_T_lidar0[:3, :3], calibration.world_T_lidar0[:3, :3], atol=1e-9)


def test_marker_axis_turns_w_about_up(capture, calibration):
    cal = calibrate(capture, CalibConfig(marker_axis="right"))
    # the marker ahead declared to be on the right: W's X is the old Y
    assert cal.world_T_lidar0[0, :3] @ calibration.world_T_lidar0[1, :3] == pytest.approx(1.0, abs=1e-4)


def test_config_errors_name_the_setting():
    with pytest.raises(HiscError, match="unknown calib setting.*wobble"):
        CalibConfig.from_dict({"wobble": 1}, "cfg.json")
    with pytest.raises(HiscError, match="marker_axis"):
        CalibConfig.from_dict({"marker_axis": "up"}, "cfg.json")


def test_sync_cli_reads_the_calib_config(sim_capture, tmp_path):
    from test_sync import gt_trajectory  # the same test-only trajectory

    from hisc4d.capture import write_tum

    write_tum(gt_trajectory(sim_capture), tmp_path / "t.tum")
    (tmp_path / "cfg.json").write_text(json.dumps({"calib": {"lidar_from_feet_m": [0.0, 0.25]}}))
    out = tmp_path / "out"
    assert main(["sync", str(sim_capture), "-o", str(out), "--trajectory", str(tmp_path / "t.tum"),
                 "--config", str(tmp_path / "cfg.json"), "--no-plot", "--no-progress"]) == 0
    doc = json.loads((out / "calib.json").read_text())
    assert doc["lidar_from_feet_m"] == [0.0, 0.25] and doc["sources"]["origin"] == "config"
    assert np.allclose(np.array(doc["R_WL"]) @ np.array(doc["R_WL"]).T, np.eye(3), atol=1e-9)
