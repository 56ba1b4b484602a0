"""TUM files, pose interpolation, keyframe choice, gravity levelling, deskew and the voxel map on constructed cases."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.errors import HiscError
from hisc4d.slam.keyframes import (KeyframeParams, deskewed_cloud, gravity_levelling, level_frame,
                                   select_keyframes, voxel_mean)
from hisc4d.slam.mapping import build_map
from hisc4d.slam.keyframes import KeyframeCloud
from hisc4d.slam.scans import ImuData, Scan
from hisc4d.slam.trajectory import Trajectory, invert, read_tum, write_tum


def pose(yaw=0.0, pitch=0.0, xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("ZY", [yaw, pitch]).as_matrix()
    T[:3, 3] = xyz
    return T


def test_tum_round_trip_and_interpolation(tmp_path):
    times = np.array([10.0, 10.05, 10.1])
    traj = Trajectory(times, np.stack([pose(0.0, 0.0, (0, 0, 0)), pose(0.2, 0.1, (1, 0, 0)), pose(0.4, 0, (2, 1, 0))]))
    write_tum(tmp_path / "t.txt", traj, "made by a test")
    back = read_tum(tmp_path / "t.txt")
    assert np.allclose(back.times, times) and np.allclose(back.poses, traj.poses, atol=1e-6)
    mid = back.at([10.025])[0]
    assert np.allclose(mid[:3, 3], [0.5, 0, 0], atol=1e-6)
    assert Rotation.from_matrix(mid[:3, :3]).magnitude() == pytest.approx(
        Rotation.from_matrix(traj.poses[1, :3, :3]).magnitude() / 2, abs=1e-6)
    assert np.allclose(back.at([0.0, 99.0]), traj.poses[[0, -1]], atol=1e-6)  # clamped


@pytest.mark.parametrize("text, what", [
    ("1 2 3\n", "line 1 has 3 values"),
    ("1 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n", "times do not increase at pose 2"),
    ("1 0 0 0 x 0 0 1\n", "line 1 is not numbers"),
    ("1 0 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n", "line 2 holds a value that is not a finite number"),
    ("1 0 0 0 0 0 0 0\n", "zero quaternion"),
    ("# only a comment\n", "holds no poses"),
])
def test_bad_tum_files_name_the_file_and_the_problem(tmp_path, text, what):
    f = tmp_path / "bad.txt"
    f.write_text(text)
    with pytest.raises(HiscError, match=what) as err:
        read_tum(f)
    assert str(f) in str(err.value)


def test_keyframes_every_metre_or_turn_but_not_for_nods():
    n = 200
    t = np.arange(n) * 0.05
    poses = np.stack([pose(0.0, 0.3 * np.sin(i), (0.02 * i, 0, 0)) for i in range(n)])  # nodding, 4 m
    keys = select_keyframes(Trajectory(t, poses), 1.0, 10.0)
    assert keys.tolist() == [0, 50, 100, 150]
    turning = np.stack([pose(np.radians(i), 0.0, (0, 0, 0)) for i in range(n)])  # 1 degree a pose, in place
    steps = np.diff(select_keyframes(Trajectory(t, turning), 1.0, 10.0))
    assert set(steps.tolist()) <= {10, 11} and len(steps) >= 17  # 10 degrees, give or take rounding


def test_gravity_levelling_recovers_the_tilt_of_the_odometry_world():
    rng = np.random.default_rng(0)
    tilt = Rotation.from_euler("xy", [0.3, -0.5])  # the odometry's world is the first (tilted) sensor frame
    n = 300
    times = np.arange(n) * 0.01
    traj = Trajectory(times, np.stack([np.eye(4)] * n))  # still, at the odometry's own start: true R = tilt^-1
    sensor_T_imu = pose(0.7, 0.0)
    up_imu = sensor_T_imu[:3, :3].T @ (tilt.as_matrix() @ [0, 0, 9.81])
    imu = ImuData(times, up_imu + rng.normal(0, 0.02, (n, 3)), rng.normal(0, 0.001, (n, 3)))
    level, tilt_deg = gravity_levelling(traj, imu, sensor_T_imu)
    assert tilt_deg == pytest.approx(np.degrees(np.arccos(tilt.as_matrix()[2, 2])), abs=0.2)
    up_world = level[:3, :3] @ traj.poses[0, :3, :3] @ sensor_T_imu[:3, :3] @ up_imu
    assert np.degrees(np.arccos(up_world[2] / np.linalg.norm(up_world))) < 0.2


def test_deskew_puts_a_moving_sensors_wall_back_on_the_wall():
    """A sensor moving at 2 m/s sweeps a wall at x = 5 for one 50 ms frame: raw points smear over 10 cm, deskewed
    ones lie on the wall."""
    w = 64
    col_times = 100.0 + np.arange(w) * 0.05 / w
    traj = Trajectory(np.array([100.0, 100.05]), np.stack([pose(xyz=(0, 0, 0)), pose(xyz=(0.1, 0, 0))]))
    az = np.linspace(-0.5, 0.5, w)
    xyz = np.zeros((4, w, 3))
    for c in range(w):
        x0 = traj.at([col_times[c]])[0][0, 3]
        for r, z in enumerate([-0.5, 0.0, 0.5, 1.0]):
            d = np.array([np.cos(az[c]), np.sin(az[c]), 0.0])
            xyz[r, c] = d * (5.0 - x0) / d[0] + [0, 0, z]
    scan = Scan(0, float(col_times[-1]), col_times, xyz, True)
    frame = traj.at([col_times[-1]])[0]
    cloud = deskewed_cloud(scan, traj, frame, KeyframeParams(voxel_m=0.001))
    world = cloud.points @ frame[:3, :3].T + frame[:3, 3]
    assert np.abs(world[:, 0] - 5.0).max() < 1e-6
    assert np.ptp(xyz[..., 0]) > 0.09  # the smear it removed
    assert np.all(cloud.views[:, 0] < 0)  # towards the sensor


def test_level_frame_keeps_heading_and_position_only():
    T = pose(1.0, 0.6, (1, 2, 3))
    L = level_frame(T)
    assert np.allclose(L[:3, 3], [1, 2, 3])
    assert np.allclose(L[2, :3], [0, 0, 1])
    assert np.arctan2(L[1, 0], L[0, 0]) == pytest.approx(1.0)


def test_voxel_mean_and_a_map_without_one_off_points():
    pts = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [1.0, 1.0, 1.0]])
    centres, = voxel_mean(pts, 0.05)
    assert sorted(map(tuple, np.round(centres, 3))) == [(0.02, 0.02, 0.02), (1.0, 1.0, 1.0)]
    floor = np.column_stack([np.repeat(np.arange(20) * 0.1, 20), np.tile(np.arange(20) * 0.1, 20), np.zeros(400)])
    up = np.tile([0.0, 0.0, 1.0], (400, 1))
    walker = np.array([[0.5, 0.5, 1.0]])
    clouds = [KeyframeCloud(np.vstack([floor, walker + [k, 0, 0]]).astype(np.float32),
                            np.vstack([up, [[0, 0, 1]]]).astype(np.float32)) for k in range(3)]
    m = build_map(clouds, np.stack([np.eye(4)] * 3))
    assert len(m.points) == 400  # the walker, seen once at each place, is gone
    assert np.all(m.normals[:, 2] > 0.99)  # towards the sensors above
    assert np.all(m.seen_by == 3)
    moved = build_map(clouds, np.stack([pose(xyz=(0, 0, 0)), pose(xyz=(5, 0, 0)), pose(xyz=(10, 0, 0))]))
    assert len(moved.points) == 0  # nothing seen twice
    assert invert(pose(0.3, 0.2, (1, 2, 3))) @ pose(0.3, 0.2, (1, 2, 3)) == pytest.approx(np.eye(4))
