"""The localisation stage: Baseline 1 (IMU only) and Baseline 2 (IMU pose + LiDAR localisation) of the first person,
from the sync stage's outputs in OUT and a LiDAR trajectory; written as persons/wearer/baseline{1,2}.npz."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hisc4d.body.layer import BodyModel
from hisc4d.calib.calibrate import read_calibration
from hisc4d.capture.trajectory import Trajectory, read_tum
from hisc4d.errors import HiscError, file_error
from hisc4d.localize.first_person import head_to_lidar_at_start, pelvis_from_lidar, procrustes_yaw, yaw_matrix
from hisc4d.localize.imu_pose import HEAD, fit_betas_to_skeleton, joints_and_rotations, place, read_resampled, \
    rest_joints, suit_smpl
from hisc4d.metrics.results import PersonResult
from hisc4d.paths import COMMON_DIR
from hisc4d.sync.pipeline import read_sync

LOCALIZE_FILE = "localize.json"
SLAM_TRAJECTORY = "traj_slam.txt"
CACHED_TRAJECTORY = "lidar_trajectory.tum"
ROLE = "wearer"


@dataclass
class LocalizeConfig:
    standing_s: float = 0.5          # the first seconds of valid mocap: the wearer stands in A-pose (t_hl)
    max_offset_change_m: float = 0.10  # an estimated t_hl farther than this from the rig's mount is not trusted
    refine_yaw: bool = True
    head_to_lidar_m: list | None = None  # overrides the estimate (head frame: +X left, +Y up, +Z forward)


@dataclass
class Localisation:
    lidar_time_s: np.ndarray
    valid: np.ndarray
    betas: np.ndarray
    baseline1: PersonResult
    baseline2: PersonResult
    lidar_positions: np.ndarray  # (F, 3) in W
    report: dict = field(default_factory=dict)


def mount_prior() -> np.ndarray:
    """The LiDAR's position in the head joint's frame from the rig file (+X left, +Y up, +Z forward)."""
    m = json.loads((COMMON_DIR / "config" / "rig.json").read_text())["lidar_mount"]
    return np.array([0.0, m["above_head_joint_m"], m["forward_of_head_joint_m"]])


def find_trajectory(out_dir: Path, given: Path | None, sync_doc: dict) -> Trajectory:
    """--trajectory, else the SLAM stage's, else the one the sync stage used, else OUT's cached one."""
    if given is not None:
        return read_tum(given)
    used = str(sync_doc.get("trajectory", ""))
    for path in (out_dir / SLAM_TRAJECTORY, Path(used) if used else None, out_dir / CACHED_TRAJECTORY):
        if path is not None and path.is_file():
            return read_tum(path)
    raise HiscError(f"{out_dir}: no LiDAR trajectory ({SLAM_TRAJECTORY} of `hisc4d map`, the sync stage's, or "
                    "--trajectory TUM)")


def lidar_in_world(traj: Trajectory, world_T_lidar0: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """LiDAR positions in W at the given times: the trajectory's world carried onto W by its first pose (the first
    scan, which the calibration placed), positions interpolated linearly."""
    w_T_traj = world_T_lidar0 @ np.linalg.inv(traj.matrices()[0])
    p = np.column_stack([np.interp(times_s, traj.times_s, traj.positions[:, k]) for k in range(3)])
    return p @ w_T_traj[:3, :3].T + w_T_traj[:3, 3]


def localize(out_dir: Path, trajectory: Path | None = None, config: LocalizeConfig = LocalizeConfig(),
             model: Path | None = None) -> Localisation:
    import torch

    out_dir = Path(out_dir)
    sync_doc = read_sync(out_dir)
    calib = read_calibration(out_dir)
    if ROLE not in calib.get("world_T_suit", {}):
        raise file_error(out_dir / "calib.json", "no world_T_suit of the wearer")
    traj = find_trajectory(out_dir, trajectory, sync_doc)
    bvh, times, valid = read_resampled(out_dir / f"{ROLE}_at_lidar.npz")
    inside = (times >= traj.times_s[0]) & (times <= traj.times_s[-1])
    if not (valid & inside).any():
        raise HiscError(f"{traj.source}: covers none of the wearer's valid frames")
    body = BodyModel.load(model, dtype=torch.float64)
    betas, bone_rms = fit_betas_to_skeleton(bvh, body)
    pelvis_rest = rest_joints(body, betas)[0]
    s_poses, s_trans = suit_smpl(bvh, body, betas)
    w_T_suit = np.array(calib["world_T_suit"][ROLE])
    lidar = lidar_in_world(traj, np.array(calib["world_T_lidar0"]), times)

    # Baseline 1 (eq. 2): the suit's translation and pose placed in W by the calibration alone
    p1, t1 = place(s_poses, s_trans, w_T_suit, pelvis_rest)
    j1, r1 = joints_and_rotations(body, p1, t1, betas)
    use = valid & inside
    first = times[np.flatnonzero(use)[0]]
    standing = use & (times <= first + config.standing_s)
    prior = mount_prior()
    warnings = []
    if config.head_to_lidar_m is not None:
        h2l, h2l_source = np.asarray(config.head_to_lidar_m, float), "config"
    else:
        h2l = head_to_lidar_at_start(lidar[standing], j1[standing, HEAD], r1[standing, HEAD])
        h2l_source = "start frames"
        if np.linalg.norm(h2l - prior) > config.max_offset_change_m:
            warnings.append(f"t_hl from the start frames {np.round(h2l, 3).tolist()} m is more than "
                            f"{config.max_offset_change_m} m from the rig's mount {prior.tolist()}; the mount is used")
            h2l, h2l_source = prior, "rig mount (estimate rejected)"

    # eq. 3 with the suit's orientation, then eq. 7: the yaw of R_WI that maps T^W onto T_pelvis
    pelvis2 = pelvis_from_lidar(lidar, r1[:, HEAD], h2l, j1[:, 0] - j1[:, HEAD])
    yaw = procrustes_yaw(j1[use, 0], pelvis2[use]) if config.refine_yaw else 0.0
    p2, _ = place(s_poses, s_trans, yaw_matrix(yaw) @ w_T_suit, pelvis_rest)
    j2, r2 = joints_and_rotations(body, p2, np.zeros_like(t1), betas)
    pelvis2 = pelvis_from_lidar(lidar, r2[:, HEAD], h2l, j2[:, 0] - j2[:, HEAD])
    t2 = pelvis2 - pelvis_rest

    b1 = PersonResult(ROLE, "baseline1", times, p1, t1, betas, valid)
    b2 = PersonResult(ROLE, "baseline2", times, p2, t2, betas, use)
    report = {"trajectory": traj.source, "frames": int(len(times)), "valid_frames": int(use.sum()),
              "betas": betas.tolist(), "bone_length_rms_m": bone_rms,
              "head_to_lidar_m": h2l.tolist(), "head_to_lidar_source": h2l_source,
              "head_to_lidar_prior_m": prior.tolist(), "standing_frames": int(standing.sum()),
              "yaw_refinement_deg": float(np.degrees(yaw)),
              "pelvis_gap_m": {"mean": float(np.linalg.norm(j1[use, 0] - pelvis2[use], axis=1).mean()),
                               "end": float(np.linalg.norm(j1[use, 0][-1] - pelvis2[use][-1]))},
              "config": asdict(config), "warnings": warnings}
    return Localisation(times, use, betas, b1, b2, lidar, report)


def write_localisation(loc: Localisation, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    paths = [loc.baseline1.save(out_dir), loc.baseline2.save(out_dir)]
    path = out_dir / LOCALIZE_FILE
    path.write_text(json.dumps(loc.report, indent=1))
    return paths + [path]
