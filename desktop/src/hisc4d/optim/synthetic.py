"""A synthetic optimization problem with a known answer, for the tests and the benchmark.

Both people of the simulator's capture script (`hisc4d.sim.motion.script_capture`: stance feet locked on the
ground, the 100STYLE walk, the start and end jumps) walk laps of a circle on a flat floor. The wearer's LiDAR rides on
its head with the rig's mount; the second person's points are the true body surface ray cast from that LiDAR at its
angular resolution, with range noise. The initial motions carry an inertial suit's kind of error: a slowly drifting
translation, small joint and heading errors.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import torch
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.optim.config import OptimConfig
from hisc4d.optim.driver import PersonInput, SceneInput
from hisc4d.optim.kinematics import HEAD
from hisc4d.paths import COMMON_DIR

CHUNK = 50  # frames ray cast together (bodies side by side in one scene)
SPACING_M = 100.0


@dataclass
class Truth:
    pose: np.ndarray
    trans: np.ndarray


@dataclass
class SyntheticProblem:
    people: list[PersonInput]
    scene: SceneInput
    truth: dict[str, Truth]
    rate_hz: float


def floor_mesh(half_size: float) -> SceneInput:
    """A square floor at z = 0, normals up, split into a 20 x 20 grid of triangle pairs."""
    mesh = o3d.geometry.TriangleMesh.create_box(2 * half_size, 2 * half_size, 1.0)
    mesh.translate((-half_size, -half_size, -1.0))
    mesh = mesh.subdivide_midpoint(2)
    return SceneInput.from_open3d(mesh)


def head_T_lidar() -> np.ndarray:
    from hisc4d.sim.capture import head_T_lidar as mount
    return mount(json.loads((COMMON_DIR / "config" / "rig.json").read_text()))


def _smooth_noise(rng: np.random.Generator, shape: tuple, sigma: float, frames: float) -> np.ndarray:
    """Gaussian noise low-passed over `frames`, rescaled to standard deviation `sigma`."""
    x = gaussian_filter1d(rng.normal(size=shape), frames, axis=0, mode="nearest")
    return x * (sigma / max(x.std(), 1e-12))


def _posed(body: BodyModel, pose: np.ndarray, trans: np.ndarray, betas: np.ndarray):
    verts, joints, rots = [], [], []
    with torch.no_grad():
        for s in range(0, len(pose), 500):
            o = body(torch.as_tensor(pose[s:s + 500], dtype=body.dtype), torch.as_tensor(betas, dtype=body.dtype),
                     torch.as_tensor(trans[s:s + 500], dtype=body.dtype))
            verts.append(o.vertices.numpy())
            joints.append(o.joints.numpy())
            rots.append(o.joint_rotations.numpy())
    return np.concatenate(verts), np.concatenate(joints), np.concatenate(rots)


def lidar_points(vertices: np.ndarray, faces: np.ndarray, world_T_lidar: np.ndarray, config: OptimConfig,
                 rng: np.random.Generator, range_noise_m: float = 0.01) -> list[np.ndarray]:
    """Per frame, the returns of the sensor's beams that hit the body (vertices (T, V, 3)), with range noise."""
    rows, cols = config.lidar_rows, config.lidar_columns
    half = np.radians(config.lidar_vfov_deg) / 2
    out = []
    for s in range(0, len(vertices), CHUNK):
        v = vertices[s:s + CHUNK]
        poses = world_T_lidar[s:s + CHUNK]
        shift = np.zeros((len(v), 3))
        shift[:, 0] = np.arange(len(v)) * SPACING_M
        scene = o3d.t.geometry.RaycastingScene()
        for i in range(len(v)):
            scene.add_triangles(o3d.core.Tensor((v[i] + shift[i]).astype(np.float32)),
                                o3d.core.Tensor(faces.astype(np.uint32)))
        rays, owner = [], []
        for i in range(len(v)):
            local = (v[i] - poses[i, :3, 3]) @ poses[i, :3, :3]
            r = np.linalg.norm(local, axis=1)
            el = np.arcsin(local[:, 2] / r)
            az = np.arctan2(local[:, 1], local[:, 0])
            row = np.round((el + half) / (2 * half) * (rows - 1)).astype(int)
            col = np.round(az / (2 * np.pi) * cols).astype(int) % cols
            code = np.unique(row * (cols + 2) + col)
            near = (code[:, None] + (np.arange(-1, 2)[:, None] * (cols + 2) + np.arange(-1, 2)).ravel()).ravel()
            cells = np.stack(np.divmod(np.unique(near), cols + 2), 1)
            cells = cells[(cells[:, 0] >= 0) & (cells[:, 0] < rows)]
            if len(cells) == 0:
                continue
            e = -half + cells[:, 0] * (2 * half) / (rows - 1)
            a = cells[:, 1] * 2 * np.pi / cols
            d = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], 1) @ poses[i, :3, :3].T
            rays.append(np.c_[np.broadcast_to(poses[i, :3, 3] + shift[i], d.shape), d])
            owner.append(np.full(len(d), i))
        per_frame = [np.zeros((0, 3)) for _ in range(len(v))]
        if rays:
            rays_all, owner_all = np.concatenate(rays), np.concatenate(owner)
            hit = scene.cast_rays(o3d.core.Tensor(rays_all.astype(np.float32)))
            t = hit["t_hit"].numpy()
            ok = np.isfinite(t) & (hit["geometry_ids"].numpy() == owner_all)
            t = t + rng.normal(0, range_noise_m, len(t))
            pts = rays_all[:, :3] + rays_all[:, 3:] * t[:, None] - shift[owner_all]
            for i in range(len(v)):
                per_frame[i] = pts[ok & (owner_all == i)]
        out.extend(per_frame)
    return out


def make_problem(duration_s: float, seed: int = 0, rate_hz: float = 20.0, body: BodyModel | None = None,
                 config: OptimConfig | None = None, drift_m: float = 0.06, jitter_m: float = 0.01,
                 joint_error_rad: float = 0.04, heading_error_deg: float = 1.5, second_offset_m: float = 0.08) \
        -> SyntheticProblem:
    from hisc4d.optim.config import load_config
    from hisc4d.sim.motion import script_capture

    body = body or BodyModel.load()
    config = config or load_config()
    rng = np.random.default_rng(seed)
    radius = 6.0
    motion = None
    length = max(3.0, 0.9 * (duration_s - 16.0))
    for _ in range(10):  # a walk the capture script can fit into the duration, shorter each try
        angles = np.arange(0.0, length / radius + 1e-9, np.pi / 6)
        route = np.c_[radius * np.cos(angles), radius * np.sin(angles), np.zeros(len(angles))]
        try:
            motion = script_capture(route, lambda x, y: np.zeros(np.shape(x)), (radius, -2.0), np.pi / 2,
                                    duration_s, seed, rate_hz=rate_hz, body=body)
            break
        except ValueError:
            length *= 0.7
    if motion is None:
        raise ValueError(f"{duration_s} s is too short for the capture script")
    scene = floor_mesh(radius + 6.0)
    wearer, second = motion.wearer, motion.second
    n = len(wearer.poses)
    _, joints, rots = _posed(body, wearer.poses, wearer.trans, wearer.betas)
    world_T_head = np.tile(np.eye(4), (n, 1, 1))
    world_T_head[:, :3, :3], world_T_head[:, :3, 3] = rots[:, HEAD], joints[:, HEAD]
    mount = head_T_lidar()
    world_T_lidar = world_T_head @ mount
    measured_lidar = world_T_lidar.copy()
    measured_lidar[:, :3, 3] += rng.normal(0, 0.005, (n, 3))
    v2, _, _ = _posed(body, second.poses, second.trans, second.betas)
    points = lidar_points(v2, body.faces.numpy(), world_T_lidar, config, rng)

    def noisy(truth, drift, offset):
        trans = truth.trans + _smooth_noise(rng, (n, 3), drift, 2 * rate_hz) + offset
        trans[:, 2] = truth.trans[:, 2] + _smooth_noise(rng, (n,), drift / 3, 2 * rate_hz)
        trans += rng.normal(0, jitter_m, (n, 3))
        body_pose = truth.poses[:, 3:] + _smooth_noise(rng, (n, 69), joint_error_rad, 0.5 * rate_hz)
        yaw = Rotation.from_euler("z", _smooth_noise(rng, (n, 1), heading_error_deg, 3 * rate_hz), degrees=True)
        root = (yaw * Rotation.from_rotvec(truth.poses[:, :3])).as_rotvec()
        return np.c_[root, body_pose], trans

    pose1, trans1 = noisy(wearer, drift_m, 0.0)
    pose2, trans2 = noisy(second, drift_m, rng.normal(0, second_offset_m, 3) * [1, 1, 0.3])
    people = [
        PersonInput("wearer", pose1, trans1, wearer.betas, imu_body_pose=pose1[:, 3:].copy(), lidar_T=measured_lidar,
                    head_to_lidar=mount[:3, 3]),
        PersonInput("second", pose2, trans2, second.betas, imu_body_pose=pose2[:, 3:].copy(), points=points,
                    viewer_T=measured_lidar),
    ]
    truth = {"wearer": Truth(wearer.poses, wearer.trans), "second": Truth(second.poses, second.trans)}
    return SyntheticProblem(people, scene, truth, rate_hz)


def vertex_error(body: BodyModel, betas: np.ndarray, pose: np.ndarray, trans: np.ndarray, truth: Truth,
                 every: int = 1) -> float:
    """Mean per-vertex distance (m) between a motion and the truth."""
    a, _, _ = _posed(body, pose[::every], trans[::every], betas)
    b, _, _ = _posed(body, truth.pose[::every], truth.trans[::every], betas)
    return float(np.linalg.norm(a - b, axis=-1).mean())
