"""The export on a small constructed output folder: SLOPER4D pickle keys, AMASS npz with world joints and LiDAR
times, points in W, TUM files, the scene mesh; a folder without results is one line."""

from __future__ import annotations

import pickle

import numpy as np
import open3d as o3d
import pytest
import torch
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.capture.trajectory import Trajectory, read_tum, write_tum
from hisc4d.cli.main import main
from hisc4d.errors import HiscError
from hisc4d.export.all import export_all
from hisc4d.metrics.results import PERSONS_DIR, POINTS_FILE, PersonResult

N = 6


@pytest.fixture(scope="module")
def body() -> BodyModel:
    return BodyModel.load()


@pytest.fixture()
def out(tmp_path):
    rng = np.random.default_rng(0)
    times = 100.0 + 0.05 * np.arange(N)
    for role in ("wearer", "second"):
        for k, method in enumerate(("baseline1", "baseline2", "ours")):
            poses = rng.normal(0, 0.1, (N, 72))
            trans = np.c_[np.arange(N) * 0.05 + k, np.full(N, 2.0 * (role == "second")), np.zeros(N)]
            PersonResult(role, method, times, poses, trans, rng.normal(0, 0.5, 10), np.ones(N, bool)).save(tmp_path)
    world_T_lidar = np.tile(np.eye(4), (N, 1, 1))
    world_T_lidar[:, :3, 3] = np.c_[np.arange(N) * 0.05, np.zeros(N), np.full(N, 1.7)]
    counts = np.array([0, 3, 2, 0, 4, 1])
    points = rng.normal(0, 0.3, (counts.sum(), 3))
    np.savez(tmp_path / PERSONS_DIR / "second" / POINTS_FILE, lidar_time_s=times, counts=counts, points=points,
             world_T_lidar=world_T_lidar)
    write_tum(Trajectory(times, world_T_lidar[:, :3, 3], np.tile([0, 0, 0, 1.0], (N, 1))),
              tmp_path / "lidar_trajectory.tum")
    o3d.io.write_triangle_mesh(str(tmp_path / "scene_mesh.ply"), o3d.geometry.TriangleMesh.create_box())
    return tmp_path, counts, points, world_T_lidar


def test_every_format_holds_what_it_should(out, body):
    folder, counts, points, world_T_lidar = out
    export_all(folder, body)
    ex = folder / "export"
    with open(ex / "sloper4d.pkl", "rb") as f:
        doc = pickle.load(f)
    assert doc["frame_num"] == N and doc["framerate"] == pytest.approx(20.0)
    fp, sp = doc["first_person"], doc["second_person"]
    assert fp["lidar_traj"].shape == (N, 9) and np.allclose(fp["lidar_traj"][:, 8], 100.0 + 0.05 * np.arange(N))
    ours = np.load(folder / "persons/wearer/ours.npz")
    assert np.array_equal(fp["opt_pose"], ours["poses"]) and np.array_equal(fp["opt_trans"], ours["trans"])
    assert np.array_equal(fp["mocap_trans"], np.load(folder / "persons/wearer/baseline1.npz")["trans"])
    assert np.array_equal(sp["trans"], np.load(folder / "persons/second/baseline2.npz")["trans"])
    assert list(sp["point_frame"]) == [1, 2, 4, 5] and sp["gender"] == "neutral"
    # frame 1's points carried into W by that scan's pose
    assert np.allclose(sp["point_clouds"][0], points[:3] + world_T_lidar[1, :3, 3], atol=1e-6)
    z = np.load(ex / "second_ours_amass.npz")
    assert z["joints"].shape == (N, 24, 3) and z["poses"].shape == (N, 72) and z["mocap_framerate"] == pytest.approx(20)
    with torch.no_grad():
        o = body(torch.as_tensor(z["poses"][:1], dtype=body.dtype), torch.as_tensor(z["betas"], dtype=body.dtype),
                 torch.as_tensor(z["trans"][:1], dtype=body.dtype))
    assert np.allclose(z["joints"][0], o.joints[0].numpy(), atol=1e-5)
    assert np.allclose(z["lidar_time_s"], 100.0 + 0.05 * np.arange(N))
    pelvis = read_tum(ex / "second_ours_pelvis.tum")
    assert np.allclose(pelvis.positions, z["joints"][:, 0], atol=1e-5)
    assert np.allclose(Rotation.from_quat(pelvis.quaternions).as_rotvec(), z["poses"][:, :3], atol=1e-5)
    pts = np.load(ex / "second_points.npz")
    assert pts["points"].shape == (counts.sum(), 3) and list(pts["counts"]) == list(counts)
    assert (ex / "scene_mesh.ply").is_file() and (ex / "lidar_trajectory.tum").is_file()


def test_the_cli_and_an_empty_folder(out, tmp_path_factory, capsys):
    folder = out[0]
    dest = tmp_path_factory.mktemp("dest")
    assert main(["export", str(folder), "-d", str(dest)]) == 0
    assert (dest / "sloper4d.pkl").is_file()
    empty = tmp_path_factory.mktemp("empty")
    with pytest.raises(HiscError, match="no results to export"):
        export_all(empty)
    assert main(["export", str(empty / "missing")]) == 2
    assert "no such output folder" in capsys.readouterr().err


def test_render_writes_the_frames(out, tmp_path_factory):
    folder = out[0]
    dest = tmp_path_factory.mktemp("render")
    assert main(["render", str(folder), "-d", str(dest), "--frames", "2"]) == 0
    assert sorted(p.name for p in dest.glob("*.png")) == ["frame_00000.png", "frame_00005.png"]
    assert main(["render", str(folder), "--method", "nothing"]) == 2


def test_view_saves_a_rerun_recording(out, tmp_path):
    rrd = tmp_path / "both.rrd"
    assert main(["view", str(out[0]), "--save", str(rrd), "--every", "2"]) == 0
    assert rrd.stat().st_size > 10_000  # the scene, three frames of two bodies
