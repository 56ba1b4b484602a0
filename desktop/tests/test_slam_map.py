"""`hisc4d map` on simulated captures whose walks end where they started: the tests' shared 20 s gym capture and a
40 s building walk for the loop closure.

The front end here is a STAND-IN: the simulator's true trajectory, exact or corrupted by odometry-like drift
(`hisc4d.slam.evaluation.drifted_trajectory`), both expressed in the first scan's tilted frame as an odometry's
world is, so that the gravity levelling is exercised too. The device's hisc-odom is checked in its own tests.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from hisc4d.cli.main import main
from hisc4d.slam.evaluation import (drifted_trajectory, ground_truth_trajectory, map_errors, trajectory_errors)
from hisc4d.slam.keyframes import level_frame
from hisc4d.slam.pipeline import load_keyframes
from hisc4d.slam.trajectory import invert, read_tum, transform_points, write_tum



@pytest.fixture(scope="module")
def capture(sim_gym20):
    """The shared 20 s gym capture (conftest), or the one $HISC_SLAM_TEST_CAPTURE names."""
    made = os.environ.get("HISC_SLAM_TEST_CAPTURE")
    return Path(made) if made else sim_gym20


@pytest.fixture(scope="module")
def truth(capture):
    return ground_truth_trajectory(capture / "gt.npz")


def odometry_file(tmp_path, traj, name):
    path = tmp_path / name
    write_tum(path, traj.transformed(invert(traj.poses[0])), "test stand-in front end")
    return path


def evaluate(out, capture, truth):
    slam = read_tum(out / "traj_slam.txt")
    errors = trajectory_errors(slam, truth)
    keys = load_keyframes(out)
    seen = np.vstack([transform_points(level_frame(g), c.points.astype(np.float64))
                      for g, c in zip(truth.at(keys.times), keys.clouds)])
    map_pts = np.asarray(o3d.io.read_point_cloud(str(out / "map.ply")).points)
    return errors, map_errors(transform_points(errors.gt_T_est, map_pts), capture / "scene.ply", seen)


@pytest.fixture(scope="module")
def exact_run(capture, truth, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("exact")
    out = tmp / "out"
    assert main(["map", str(capture), "-o", str(out), "--odom", str(odometry_file(tmp, truth, "odom.txt")),
                 "--no-progress"]) == 0
    return out


def test_map_and_mesh_of_true_poses_lie_on_the_scene(exact_run, capture, truth):
    out = exact_run
    for name in ("traj_odom.txt", "traj_slam.txt", "keyframes.npz", "keyframe_clouds.npz", "loops.json",
                 "map.ply", "scene_mesh.ply", "trajectory_top.png", "timing.json"):
        assert (out / name).is_file(), name
    keys = np.load(out / "keyframes.npz")
    assert float(keys["tilt_deg"]) == pytest.approx(45.0, abs=1.0)  # the mount's tilt, taken out by gravity
    errors, m = evaluate(out, capture, truth)
    assert errors.ate_rmse_m < 0.02
    assert m.map_to_scene_m < 0.02 and m.chamfer_m < 0.03
    mesh = o3d.io.read_triangle_mesh(str(out / "scene_mesh.ply"))
    assert len(mesh.triangles) > 1000 and mesh.has_vertex_normals()
    rs = o3d.t.geometry.RaycastingScene()
    rs.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(o3d.io.read_triangle_mesh(str(capture / "scene.ply"))))
    verts = transform_points(errors.gt_T_est, np.asarray(mesh.vertices)).astype(np.float32)
    assert np.median(rs.compute_distance(o3d.core.Tensor(verts)).numpy()) < 0.03


def test_a_rerun_starts_from_the_cache(exact_run, capture):
    """No --odom and no hisc-odom needed: every stage's output is there and nothing is recomputed."""
    before = {p.name: p.stat().st_mtime_ns for p in exact_run.iterdir()
              if p.name not in ("trajectory_top.png", "timing.json")}
    assert main(["map", str(capture), "-o", str(exact_run), "--odom-bin", "/nonexistent", "--no-progress"]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in exact_run.iterdir() if p.name in before}
    assert before == after


@pytest.fixture(scope="module")
def loop_capture() -> Path:
    """A 40 s walk through the building, 25 m out and back to where it started (made once, hisc4d.sim.cache)."""
    from hisc4d.sim.cache import simulated_capture

    return simulated_capture("building", 40.0, 0)


def test_loop_closure_lowers_the_drift_of_a_walk_back_to_its_start(loop_capture, tmp_path):
    """A stand-in front end whose heading drifts 0.3 degrees a metre ends 0.67 m from the start; the loops at the
    way back must be the true places (the building's look-alike places and a corridor turned round are not) and
    the pose graph must take most of the drift out."""
    truth = ground_truth_trajectory(loop_capture / "gt.npz")
    drifted = drifted_trajectory(truth, seed=1, yaw_deg_per_m=0.3, scale_error=0.02)
    out = tmp_path / "out"
    assert main(["map", str(loop_capture), "-o", str(out), "--odom", str(odometry_file(tmp_path, drifted, "odom.txt")),
                 "--no-mesh", "--no-progress"]) == 0
    loops = [lp for lp in json.loads((out / "loops.json").read_text()) if lp["accepted"]]
    assert loops
    keys = np.load(out / "keyframes.npz")
    true_levels = np.array([level_frame(g) for g in truth.at(keys["times"])])
    for lp in loops:
        error = invert(invert(true_levels[lp["match"]]) @ true_levels[lp["query"]]) @ np.array(lp["match_T_query"])
        assert np.linalg.norm(error[:3, 3]) < 0.1
        assert np.degrees(np.arccos(np.clip((np.trace(error[:3, :3]) - 1) / 2, -1, 1))) < 2.0
    before = trajectory_errors(read_tum(out / "traj_odom.txt").transformed(keys["levelling"]), truth)
    after = trajectory_errors(read_tum(out / "traj_slam.txt"), truth)
    assert before.start_to_end_m > 0.5
    assert after.start_to_end_m < 0.2 * before.start_to_end_m
    assert after.ate_rmse_m < 0.6 * before.ate_rmse_m


def test_bad_inputs_give_one_line(capture, tmp_path, capsys):
    assert main(["map", str(tmp_path / "nothing"), "-o", str(tmp_path / "o")]) == 2
    assert "nothing: no such capture" in capsys.readouterr().err
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n")
    assert main(["map", str(capture), "-o", str(tmp_path / "o1"), "--odom", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.txt: line 1 has 3 values" in err[0]
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("5.0 0 0 0 0 0 0 1\n5.05 0.1 0 0 0 0 0 1\n5.1 0.2 0 0 0 0 0 1\n")
    assert main(["map", str(capture), "-o", str(tmp_path / "o2"), "--odom", str(elsewhere), "--no-progress"]) == 2
    assert "keyframe scans of the trajectory were found" in capsys.readouterr().err
    assert main(["map", str(capture), "-o", str(tmp_path / "o3"), "--voxel", "0"]) == 2
    assert "--voxel must be positive" in capsys.readouterr().err
