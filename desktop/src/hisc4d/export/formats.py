"""One writer per format, from the results in OUT (docs/optimize.md, Export)."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.capture.trajectory import Trajectory, read_tum, write_tum
from hisc4d.metrics.results import PersonPoints, PersonResult

CHUNK = 256


def world_joints(body: BodyModel, r: PersonResult) -> np.ndarray:
    """(F, 24, 3) SMPL joints in W."""
    out = []
    with torch.no_grad():
        for s in range(0, len(r.poses), CHUNK):
            o = body(torch.as_tensor(r.poses[s:s + CHUNK], dtype=body.dtype),
                     torch.as_tensor(r.betas, dtype=body.dtype), torch.as_tensor(r.trans[s:s + CHUNK], dtype=body.dtype))
            out.append(o.joints.double().numpy())
    return np.concatenate(out)


def write_amass(path: Path, body: BodyModel, r: PersonResult) -> Path:
    """AMASS's npz keys (poses, trans, betas, gender, mocap_framerate) plus the world joints (F, 24, 3), the LiDAR
    frame times (sensor clock) and the valid mask. Z up, as AMASS."""
    rate = 1.0 / float(np.median(np.diff(r.lidar_time_s))) if len(r.lidar_time_s) > 1 else 0.0
    np.savez(path, poses=r.poses, trans=r.trans, betas=r.betas, gender="neutral", mocap_framerate=rate,
             joints=world_joints(body, r), lidar_time_s=r.lidar_time_s, valid=r.valid, method=r.method)
    return path


def points_world(points: PersonPoints) -> list[np.ndarray]:
    starts = np.concatenate([[0], np.cumsum(points.counts)])
    return [points.points[starts[i]:starts[i + 1]] @ points.world_T_lidar[i, :3, :3].T + points.world_T_lidar[i, :3, 3]
            for i in range(len(points.counts))]


def lidar_traj_rows(traj: Trajectory) -> np.ndarray:
    """SLOPER4D's lidar_traj: (N, 9) rows of frame id, x, y, z, qx, qy, qz, qw, time."""
    q = traj.quaternions if traj.quaternions is not None else np.tile([0, 0, 0, 1.0], (len(traj), 1))
    return np.column_stack([np.arange(len(traj)), traj.positions, q, traj.times_s])


def write_sloper4d(path: Path, results: dict[str, dict[str, PersonResult]], traj: Trajectory,
                   points: PersonPoints | None) -> Path:
    """The published SLOPER4D pickle's keys (../shared/docs/peers.md): `pose`/`mocap_trans` the suit alone
    (Baseline 1), the second person's `trans` its tracked, ICP-placed translation (Baseline 2), `opt_pose` /
    `opt_trans` ours."""
    def get(role, method):
        return results.get(role, {}).get(method)

    wearer_b1, wearer_ours = get("wearer", "baseline1"), get("wearer", "ours")
    any_result = next(r for m in results.values() for r in m.values())
    rate = 1.0 / float(np.median(np.diff(any_result.lidar_time_s)))
    doc = {"framerate": rate, "frame_num": len(any_result.lidar_time_s),
           "first_person": {"lidar_traj": lidar_traj_rows(traj)}}
    if wearer_b1 is not None:
        doc["first_person"].update(pose=wearer_b1.poses, mocap_trans=wearer_b1.trans, beta=wearer_b1.betas)
    if wearer_ours is not None:
        doc["first_person"].update(opt_pose=wearer_ours.poses, opt_trans=wearer_ours.trans)
    second = {}
    if get("second", "baseline1") is not None:
        b1 = get("second", "baseline1")
        second.update(pose=b1.poses, mocap_trans=b1.trans, beta=b1.betas, gender="neutral")
    if get("second", "baseline2") is not None:
        second["trans"] = get("second", "baseline2").trans
    if get("second", "ours") is not None:
        second.update(opt_pose=get("second", "ours").poses, opt_trans=get("second", "ours").trans)
    if points is not None:
        frames = np.flatnonzero(points.counts > 0)
        world = points_world(points)
        second.update(point_clouds=[world[i].astype(np.float32) for i in frames], point_frame=frames)
    if second:
        doc["second_person"] = second
    with open(path, "wb") as f:
        pickle.dump(doc, f, protocol=4)
    return path


def write_points(path: Path, points: PersonPoints) -> Path:
    """The second person's cropped points in W: `points` (sum, 3), `counts` (F,), `lidar_time_s` (F,)."""
    world = points_world(points)
    np.savez(path, points=np.concatenate(world).astype(np.float32) if world else np.zeros((0, 3), np.float32),
             counts=points.counts, lidar_time_s=points.lidar_time_s)
    return path


def write_pelvis_tum(path: Path, body: BodyModel, r: PersonResult) -> Path:
    """The pelvis joint's position and the body's global orientation per valid frame, TUM."""
    j = world_joints(body, r)[:, 0]
    keep = r.valid
    q = Rotation.from_rotvec(r.poses[keep, :3]).as_quat()
    write_tum(Trajectory(r.lidar_time_s[keep], j[keep], q, source=str(path)), path)
    return path


def read_trajectory(path: Path) -> Trajectory:
    return read_tum(path)
