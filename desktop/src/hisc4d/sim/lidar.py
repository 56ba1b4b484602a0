"""A simulated Ouster OS1: ranges per column at each column's firing time (motion distortion included), and IMU.

Rays come from the decoder's own XYZ table (`hisc4d.io.ouster.xyz.make_xyz_lut`), so that decoding the encoded
ranges puts every point back where its ray hit. The decoder computes a point as `range_mm * D + O` (D in metres
per millimetre, |D| = 0.001; O in metres). O is not where the beam leaves the sensor: the beam origin is
`B = O + n * u` with `u = D / |D|` and `n` the beam origin offset `lidar_origin_to_beam_origin_mm` (in m). A ray
cast from B that hits at distance s (m) therefore has `range_mm = (s + n) / |D|`, and decodes to B + s u exactly,
up to the 1 mm (8 mm low bandwidth) quantisation.

World frame: metres, Z up, gravity -Z. Times are seconds from capture start; packet timestamps are those times
in ns (plus an optional clock offset).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.io.ouster.encode import encode_legacy_imu_packets, encode_lidar_packets, quantise_range_mm
from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.io.ouster.xyz import make_xyz_lut

GRAVITY_MPS2 = 9.80665
IMU_RATE_HZ = 100.0
# An OS1's IMU (ICM-20948 class) at 100 Hz: white noise per sample.
DEFAULT_ACCEL_NOISE_MPS2 = 0.02
DEFAULT_GYRO_NOISE_RPS = 0.002

PoseAt = Callable[[np.ndarray], np.ndarray]                        # times (N,) s -> (N, 4, 4) world_T_sensor
RayCast = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]  # -> distances (N,) m, hit ids (N,)


@dataclass(frozen=True)
class LidarNoise:
    range_sigma_m: float = 0.02       # Gaussian range noise of an OS1 at indoor ranges (1-3 cm)
    dropout_probability: float = 0.005  # returns lost at random (dark or grazing surfaces)
    min_range_m: float = 0.4          # nearer than this the sensor reports no return
    max_range_m: float = 120.0        # farther than this too


T = TypeVar("T")
NO_NOISE = LidarNoise(range_sigma_m=0.0, dropout_probability=0.0)


@dataclass(frozen=True)
class BeamRays:
    """Every pixel's ray in the sensor frame, in the decoder's staggered (H, W) order."""

    start_m: np.ndarray       # (H, W, 3) beam origin
    direction: np.ndarray     # (H, W, 3) unit
    range_at_start_m: np.ndarray  # (H, W) the range the decoder counts from its O to the beam origin
    mm_per_m: np.ndarray      # (H, W) 1 / |D|: decoder range units per metre along the ray


@dataclass
class SimulatedFrame:
    frame_id: int
    range_mm: np.ndarray        # (H, W) uint32, staggered as the decoder outputs it; 0 = no return
    timestamp_ns: np.ndarray    # (W,) uint64
    measurement_id: np.ndarray  # (W,) uint16
    column_time_s: np.ndarray   # (W,) float64 firing time of each column
    world_T_sensor: np.ndarray  # (W, 4, 4) ground-truth pose of the sensor frame at each column's time
    hit_id: np.ndarray          # (H, W) int64 what the raycaster hit; -1 where there is no return


@dataclass
class ImuSamples:
    time_s: np.ndarray        # (N,)
    timestamp_ns: np.ndarray  # (N,) uint64
    accel_mps2: np.ndarray    # (N, 3) specific force in the IMU frame, bias and noise included
    gyro_rps: np.ndarray      # (N, 3) angular velocity of the IMU frame in itself, bias and noise included
    world_T_imu: np.ndarray   # (N, 4, 4) ground truth


def beam_rays(info: SensorInfo) -> BeamRays:
    lut = make_xyz_lut(info)
    metres_per_mm = np.linalg.norm(lut.direction, axis=-1)
    unit = lut.direction / metres_per_mm[..., None]
    beam = info.beam_to_lidar_transform
    n_mm = beam[0, 3] if beam[2, 3] == 0 else math.hypot(beam[0, 3], beam[2, 3])
    range_at_start_m = np.full(metres_per_mm.shape, n_mm * 0.001)
    return BeamRays(lut.offset + unit * range_at_start_m[..., None], unit, range_at_start_m, 1.0 / metres_per_mm)


def column_times(info: SensorInfo, frame_start_s: float) -> np.ndarray:
    """Each measurement column fires at its own time: column c at start + c / (W * fps)."""
    w = info.columns_per_frame
    return frame_start_s + np.arange(w, dtype=np.float64) / (w * info.fps)


def run_ahead(items: Iterator[T]) -> Iterator[T]:
    """The items of `items`, the next one made in a worker thread while the caller works on the current one."""
    with ThreadPoolExecutor(max_workers=1) as worker:
        pending = worker.submit(next, items, None)
        while (item := pending.result()) is not None:
            pending = worker.submit(next, items, None)
            yield item


@dataclass
class _CastFrame:
    frame_start_s: float
    column_time_s: np.ndarray   # (W,)
    world_T_sensor: np.ndarray  # (W, 4, 4)
    distance_m: np.ndarray      # (H, W) inf where the ray hits nothing
    hit_id: np.ndarray          # (H, W) int64


def _cast_frames(info: SensorInfo, rays: BeamRays, lidar_pose_at: PoseAt, raycast: RayCast, t_start: float,
                 n_frames: int, before_frame: Callable[[float, np.ndarray], None] | None) -> Iterator[_CastFrame]:
    h, w = info.pixels_per_column, info.columns_per_frame
    # Column-major (W, H, 3) rays: one column shares one pose, so a column is one contiguous block of the product.
    start_wh = np.ascontiguousarray(rays.start_m.transpose(1, 0, 2))
    direction_wh = np.ascontiguousarray(rays.direction.transpose(1, 0, 2))
    for k in range(n_frames):
        frame_start = t_start + k / info.fps
        times = column_times(info, frame_start)
        if before_frame is not None:
            before_frame(frame_start, times)
        poses = np.asarray(lidar_pose_at(times), np.float64)
        r_t = poses[:, :3, :3].transpose(0, 2, 1)
        # The raycaster sees the rays in pixel order (row-major H, W), as the frame stores them.
        origins = np.ascontiguousarray((start_wh @ r_t + poses[:, None, :3, 3]).transpose(1, 0, 2))
        directions = np.ascontiguousarray((direction_wh @ r_t).transpose(1, 0, 2))
        distance, hit = raycast(origins.reshape(-1, 3), directions.reshape(-1, 3))
        yield _CastFrame(frame_start, times, poses, np.asarray(distance, np.float64).reshape(h, w),
                         np.asarray(hit).astype(np.int64).reshape(h, w))


def simulate_frames(
    info: SensorInfo,
    lidar_pose_at: PoseAt,
    raycast: RayCast,
    t_start: float = 0.0,
    n_frames: int = 1,
    rng: np.random.Generator | None = None,
    noise: LidarNoise = LidarNoise(),
    first_frame_id: int = 0,
    timestamp_offset_ns: int = 0,
    before_frame: Callable[[float, np.ndarray], None] | None = None,
    cast_ahead: bool = False,
) -> Iterator[SimulatedFrame]:
    """Frames of the sensor moving along `lidar_pose_at` (world_T_sensor, the frame the decoder's points are in).

    `raycast` gets world ray origins and unit directions (N, 3) and returns hit distances (inf for none) and hit
    ids. `before_frame(frame_start_s, column_times_s)` is called before each frame's cast, for a caller that moves
    bodies in its scene frame by frame. With `cast_ahead` the next frame is cast in a worker thread while this one
    is measured and used (`raycast` and `before_frame` are then called from that thread, in frame order).
    """
    rng = rng if rng is not None else np.random.default_rng()
    rays = beam_rays(info)
    measurement_id = np.arange(info.columns_per_frame, dtype=np.uint16)
    casts = _cast_frames(info, rays, lidar_pose_at, raycast, t_start, n_frames, before_frame)
    for k, cast in enumerate(run_ahead(casts) if cast_ahead else casts):
        range_mm = _measured_range_mm(info, rays, cast.distance_m, rng, noise)
        hit = cast.hit_id
        hit[range_mm == 0] = -1
        yield SimulatedFrame(
            frame_id=(first_frame_id + k) & 0xFFFF,
            range_mm=range_mm,
            timestamp_ns=np.round(cast.column_time_s * 1e9).astype(np.uint64) + np.uint64(timestamp_offset_ns),
            measurement_id=measurement_id.copy(),
            column_time_s=cast.column_time_s,
            world_T_sensor=cast.world_T_sensor,
            hit_id=hit,
        )


def _measured_range_mm(info: SensorInfo, rays: BeamRays, distance_m: np.ndarray, rng: np.random.Generator,
                       noise: LidarNoise) -> np.ndarray:
    measured = distance_m + rays.range_at_start_m
    if noise.range_sigma_m > 0:
        measured = measured + rng.normal(0.0, noise.range_sigma_m, measured.shape)
    returned = np.isfinite(distance_m) & (measured >= noise.min_range_m) & (measured <= noise.max_range_m)
    if noise.dropout_probability > 0:
        returned &= rng.random(measured.shape) >= noise.dropout_probability
    range_mm = np.where(returned, np.round(np.where(returned, measured, 0.0) * rays.mm_per_m), 0)
    return quantise_range_mm(range_mm.astype(np.uint32), info)


def frame_packets(info: SensorInfo, frame: SimulatedFrame, **pixel_fields) -> list[bytes]:
    """The lidar packets of a simulated frame; `pixel_fields` (reflectivity, signal, near_ir) are (H, W)."""
    return encode_lidar_packets(info, frame.frame_id, frame.timestamp_ns, frame.measurement_id, frame.range_mm,
                                **pixel_fields)


def open3d_raycaster(vertices: np.ndarray, faces: np.ndarray) -> RayCast:
    """A raycaster over one triangle mesh; hit ids are triangle indices (-1 where the ray hits nothing)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(faces, np.uint32)))

    def raycast(origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rays = np.concatenate([origins, directions], axis=1).astype(np.float32)
        result = scene.cast_rays(o3d.core.Tensor(rays))
        distance = result["t_hit"].numpy().astype(np.float64)
        ids = result["primitive_ids"].numpy().astype(np.int64)
        ids[ids == o3d.t.geometry.RaycastingScene.INVALID_ID] = -1
        return distance, ids

    return raycast


def sensor_T_imu(info: SensorInfo) -> np.ndarray:
    """The metadata's imu_to_sensor_transform with its translation in metres."""
    t = np.array(info.imu_to_sensor_transform, np.float64)
    t[:3, 3] *= 0.001
    return t


def simulate_imu(
    info: SensorInfo,
    lidar_pose_at: PoseAt,
    t_start: float,
    duration_s: float,
    rng: np.random.Generator | None = None,
    rate_hz: float = IMU_RATE_HZ,
    accel_bias_mps2=(0.0, 0.0, 0.0),
    gyro_bias_rps=(0.0, 0.0, 0.0),
    accel_noise_mps2: float = DEFAULT_ACCEL_NOISE_MPS2,
    gyro_noise_rps: float = DEFAULT_GYRO_NOISE_RPS,
    world_acceleration_at: Callable[[np.ndarray], np.ndarray] | None = None,
    body_angular_velocity_at: Callable[[np.ndarray], np.ndarray] | None = None,
    differentiation_step_s: float = 1e-3,
    timestamp_offset_ns: int = 0,
) -> ImuSamples:
    """IMU samples at `rate_hz` of the sensor moving along `lidar_pose_at` (world_T_sensor).

    The accelerometer measures specific force `R_wi^T (a - g)` with g = (0, 0, -9.80665), a the acceleration of
    the IMU's own origin (lever arm included); the gyro the angular velocity in the IMU frame. Without the
    optional analytic `world_acceleration_at(t) -> (N, 3)` (of the IMU origin) and
    `body_angular_velocity_at(t) -> (N, 3)` (in the IMU frame), both come from central differences of the pose.
    """
    rng = rng if rng is not None else np.random.default_rng()
    n = int(math.floor(duration_s * rate_hz + 1e-9))
    times = t_start + np.arange(n, dtype=np.float64) / rate_hz
    h = differentiation_step_s
    s_t_i = sensor_T_imu(info)
    world_T_imu = np.asarray(lidar_pose_at(np.concatenate([times - h, times, times + h])), np.float64) @ s_t_i
    before, now, after = world_T_imu[:n], world_T_imu[n : 2 * n], world_T_imu[2 * n :]
    r_now = now[:, :3, :3]
    if world_acceleration_at is None:
        accel_world = (after[:, :3, 3] - 2.0 * now[:, :3, 3] + before[:, :3, 3]) / (h * h)
    else:
        accel_world = np.asarray(world_acceleration_at(times), np.float64)
    if body_angular_velocity_at is None:
        relative = np.einsum("nji,njk->nik", before[:, :3, :3], after[:, :3, :3])  # R(t-h)^T R(t+h)
        gyro = Rotation.from_matrix(relative).as_rotvec() / (2.0 * h)
    else:
        gyro = np.asarray(body_angular_velocity_at(times), np.float64)
    gravity = np.array([0.0, 0.0, -GRAVITY_MPS2])
    specific_force = np.einsum("nji,nj->ni", r_now, accel_world - gravity)
    accel = specific_force + np.asarray(accel_bias_mps2, np.float64) + rng.normal(0.0, accel_noise_mps2, (n, 3))
    gyro = gyro + np.asarray(gyro_bias_rps, np.float64) + rng.normal(0.0, gyro_noise_rps, (n, 3))
    return ImuSamples(times, np.round(times * 1e9).astype(np.uint64) + np.uint64(timestamp_offset_ns), accel, gyro,
                      now)


def imu_packets(samples: ImuSamples) -> list[bytes]:
    """LEGACY IMU packets of the samples, one per sample."""
    return encode_legacy_imu_packets(samples.timestamp_ns, samples.accel_mps2, samples.gyro_rps)
