"""The simulated OS1: decoded points land on the scene (static and moving), and the IMU measures what it should."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hisc4d.io.datagram import Datagram
from hisc4d.io.ouster.encode import SIM_IMU_PORT, SIM_LIDAR_PORT, sensor_info_for_simulation
from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.source import DecodeStats, iter_decode_datagrams
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.sim.lidar import (
    GRAVITY_MPS2,
    NO_NOISE,
    LidarNoise,
    column_times,
    frame_packets,
    imu_packets,
    open3d_raycaster,
    sensor_T_imu,
    simulate_frames,
    simulate_imu,
)

ROOM_LOW, ROOM_HIGH = np.array([-4.0, -3.0, 0.0]), np.array([6.0, 5.0, 3.0])
SENSOR_AT = np.array([0.5, 0.2, 1.5])


def box_room(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 12 triangles of an axis-aligned box; corner index = 4 ix + 2 iy + iz."""
    corners = np.array([[(low, high)[ix][0], (low, high)[iy][1], (low, high)[iz][2]]
                        for ix in (0, 1) for iy in (0, 1) for iz in (0, 1)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return corners, np.array([t for q in quads for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])


def distance_to_room(points: np.ndarray) -> np.ndarray:
    return np.minimum(np.abs(points - ROOM_LOW), np.abs(points - ROOM_HIGH)).min(axis=-1)


def static_pose(pose: np.ndarray):
    return lambda t: np.broadcast_to(pose, (len(t), 4, 4))


def moving_pose(t: np.ndarray) -> np.ndarray:
    """Walking along +x at 1.5 m/s while turning at 2 rad/s about a tilted axis: 7.5 cm and 0.1 rad per frame."""
    t = np.asarray(t, np.float64)
    pose = np.zeros((len(t), 4, 4))
    pose[:, :3, :3] = Rotation.from_rotvec(np.outer(2.0 * t, [0.2, 0.1, 1.0] / np.linalg.norm([0.2, 0.1, 1.0])))\
        .as_matrix()
    pose[:, :3, 3] = SENSOR_AT + np.outer(t, [1.5, 0.0, 0.0])
    pose[:, 3, 3] = 1.0
    return pose


@pytest.fixture(scope="module")
def info(ouster_dir):
    return sensor_info_for_simulation(ouster_dir / "metadata" / "3_0_1_os-122246000293-128.json", "1024x20")[1]


@pytest.fixture(scope="module")
def room_raycast():
    return open3d_raycaster(*box_room(ROOM_LOW, ROOM_HIGH))


def decode_packets(info, lidar_packets, imu=()):
    datagrams = [Datagram(time_ns=i, src_port=SIM_LIDAR_PORT, dst_port=SIM_LIDAR_PORT, payload=p)
                 for i, p in enumerate(lidar_packets)]
    datagrams += [Datagram(time_ns=i, src_port=SIM_IMU_PORT, dst_port=SIM_IMU_PORT, payload=p)
                  for i, p in enumerate(imu)]
    stats = DecodeStats()
    items = list(iter_decode_datagrams(datagrams, info, stats))
    assert not stats.rejected
    return items


def world_points(frame, info, poses):
    """Decoded sensor-frame points taken to the world by one pose per column."""
    xyz = cartesian(frame.range, make_xyz_lut(info))
    world = np.einsum("cij,hcj->hci", poses[:, :3, :3], xyz) + poses[:, :3, 3]
    return world[frame.range > 0]


def test_column_times_follow_the_mode(info):
    times = column_times(info, 2.0)
    assert times[0] == 2.0 and np.allclose(np.diff(times), 1.0 / (1024 * 20))


def test_static_noise_free_points_are_on_the_walls(info, room_raycast):
    pose = np.eye(4)
    pose[:3, 3] = SENSOR_AT
    sim = next(simulate_frames(info, static_pose(pose), room_raycast, rng=np.random.default_rng(0), noise=NO_NOISE))
    (frame,) = decode_packets(info, frame_packets(info, sim))
    assert np.array_equal(frame.range, sim.range_mm) and np.array_equal(frame.timestamp, sim.timestamp_ns)
    assert np.all(frame.range > 0)  # a closed room: every ray returns
    assert distance_to_room(world_points(frame, info, sim.world_T_sensor)).max() < 0.001


@pytest.mark.parametrize("profile, sigma", [("RNG19_RFL8_SIG16_NIR16", 0.015), ("RNG15_RFL8_NIR8", 0.01)])
def test_static_noisy_points_are_within_noise_of_the_walls(profile, sigma, ouster_dir, room_raycast):
    _, info = sensor_info_for_simulation(ouster_dir / "metadata" / "3_0_1_os-122246000293-128.json", "1024x20",
                                         profile)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("xyz", [0.1, -0.05, 0.7]).as_matrix()
    pose[:3, 3] = SENSOR_AT
    noise = LidarNoise(range_sigma_m=sigma, dropout_probability=0.02)
    sim = next(simulate_frames(info, static_pose(pose), room_raycast, rng=np.random.default_rng(1), noise=noise))
    clean = next(simulate_frames(info, static_pose(pose), room_raycast, noise=NO_NOISE))
    (frame,) = decode_packets(info, frame_packets(info, sim))
    dropped = np.mean(frame.range == 0)
    assert 0.015 < dropped < 0.025
    range_step = 0.008 if profile == "RNG15_RFL8_NIR8" else 0.001
    quantum = range_step / 2
    d = distance_to_room(world_points(frame, info, sim.world_T_sensor))
    assert np.mean(d < 3 * sigma + 0.001 + quantum) > 0.99
    assert d.max() < 6 * sigma + 0.001 + quantum
    both = (frame.range > 0) & (clean.range_mm > 0)
    range_error_m = (frame.range[both].astype(np.int64) - clean.range_mm[both]) * 0.001
    # Both ranges are rounded to the range unit, which adds its uniform variance twice.
    expected_std = np.sqrt(sigma**2 + 2 * range_step**2 / 12)
    assert abs(np.std(range_error_m) / expected_std - 1.0) < 0.03 and abs(np.mean(range_error_m)) < 0.001


def test_moving_sensor_points_land_on_walls_with_per_column_poses(info, room_raycast):
    frames = list(simulate_frames(info, moving_pose, room_raycast, t_start=0.3, n_frames=2,
                                  rng=np.random.default_rng(2), noise=NO_NOISE, first_frame_id=65535))
    packets = [p for f in frames for p in frame_packets(info, f)]
    decoded = [x for x in decode_packets(info, packets) if isinstance(x, LidarFrame)]
    assert [f.frame_id for f in decoded] == [65535, 0]
    for sim, frame in zip(frames, decoded):
        assert np.allclose(sim.column_time_s[0], 0.3 + (sim.frame_id != 65535) * 0.05)
        assert distance_to_room(world_points(frame, info, sim.world_T_sensor)).max() < 0.001
        # One pose for the whole frame puts points decimetres off: the per-column timing is what places them.
        one_pose = np.broadcast_to(sim.world_T_sensor[0], sim.world_T_sensor.shape)
        assert np.percentile(distance_to_room(world_points(frame, info, one_pose)), 90) > 0.05


def test_returns_outside_the_range_limits_are_dropped(info):
    h, w = info.pixels_per_column, info.columns_per_frame
    distance = np.tile(np.array([0.1, 50.0, 130.0, np.inf]), h * w // 4)

    def raycast(origins, directions):
        return distance, np.arange(len(distance))

    sim = next(simulate_frames(info, static_pose(np.eye(4)), raycast, noise=NO_NOISE))
    r = sim.range_mm.ravel()
    assert not r[0::4].any() and not r[2::4].any() and not r[3::4].any()
    # 50 m from the beam origin is 50 m plus the beam offset in the decoder's range (1 mm per mm)
    assert np.all(np.abs(r[1::4].astype(int) - 50_017) <= 1)
    assert np.all(sim.hit_id.ravel()[0::4] == -1) and np.all(sim.hit_id.ravel()[1::4] >= 0)


def test_imu_at_rest_measures_gravity_up(info):
    tilt = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    pose = np.eye(4)
    pose[:3, :3] = tilt
    pose[:3, 3] = SENSOR_AT
    bias = np.array([0.05, -0.03, 0.02])
    samples = simulate_imu(info, static_pose(pose), 1.0, 5.0, rng=np.random.default_rng(3), accel_bias_mps2=bias)
    assert len(samples.time_s) == 500 and np.allclose(np.diff(samples.time_s), 0.01)
    up_in_imu = (tilt @ sensor_T_imu(info)[:3, :3]).T @ [0.0, 0.0, 1.0]
    mean = samples.accel_mps2.mean(axis=0)
    assert np.abs(mean - GRAVITY_MPS2 * up_in_imu - bias).max() < 0.01
    assert np.abs(samples.gyro_rps.mean(axis=0)).max() < 0.001
    batches = decode_packets(info, [], imu_packets(samples))
    decoded = np.concatenate([b.accel for b in batches])
    np.testing.assert_allclose(decoded, samples.accel_mps2, rtol=3e-7, atol=1e-6)
    assert np.array_equal(np.concatenate([b.ts for b in batches]), samples.timestamp_ns)


def test_imu_gyro_integrates_to_the_yaw_and_sees_the_lever_arm(info):
    yaw_rate = 3.0

    def spinning(t):
        pose = np.zeros((len(t), 4, 4))
        pose[:, :3, :3] = Rotation.from_euler("z", yaw_rate * np.asarray(t)[:, None]).as_matrix()
        pose[:, :3, 3] = SENSOR_AT
        pose[:, 3, 3] = 1.0
        return pose

    samples = simulate_imu(info, spinning, 0.0, 2.0, rng=np.random.default_rng(4))
    yaw = np.sum(samples.gyro_rps[:, 2]) / 100.0
    assert abs(yaw - yaw_rate * 2.0) < 0.005
    assert np.abs(samples.gyro_rps[:, :2].mean(axis=0)).max() < 0.001
    # The IMU sits off the spin axis: it feels the centripetal acceleration w^2 r towards the axis.
    lever = sensor_T_imu(info)[:2, 3]
    centripetal = -(yaw_rate**2) * lever
    np.testing.assert_allclose(samples.accel_mps2[:, :2].mean(axis=0), centripetal, atol=0.005)
    np.testing.assert_allclose(samples.accel_mps2[:, 2].mean(), GRAVITY_MPS2, atol=0.005)
