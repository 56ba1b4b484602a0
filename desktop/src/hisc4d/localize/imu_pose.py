"""The wearer's mocap as SMPL in W (paper eq. 2): the BVH channels at the LiDAR frame times converted to SMPL pose
(hisc4d.mocap.smpl_convert), a shape fitted to the suit's skeleton, and the suit frame placed in W by calibration."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hisc4d.body.layer import BodyModel
from hisc4d.body.model_file import JOINT_NAMES, PARENTS
from hisc4d.errors import file_error
from hisc4d.mocap.bvh import Bvh, Joint
from hisc4d.mocap.smpl_convert import bvh_to_smpl, detect_skeleton, rest_positions

HEAD = JOINT_NAMES.index("head")
CHUNK = 512  # frames posed at once
BETA_PRIOR_M = 0.002  # one unit of shape coefficient weighs as much as 2 mm of bone-length error


@dataclass
class SmplFrames:
    """SMPL pose per LiDAR frame in some frame of reference (Y-up suit or Z-up W)."""
    lidar_time_s: np.ndarray  # (F,)
    poses: np.ndarray         # (F, 72) axis-angle, the placement folded into the first three
    trans: np.ndarray         # (F, 3)
    valid: np.ndarray         # (F,)


def read_resampled(path: Path) -> tuple[Bvh, np.ndarray, np.ndarray]:
    """The sync stage's <role>_at_lidar.npz as a Bvh of its frames, with the LiDAR times and the valid mask."""
    if not path.is_file():
        raise file_error(path, "no resampled mocap (run `hisc4d sync CAPTURE -o OUT` first)")
    try:
        z = np.load(path)
        names, parents, offsets = list(z["joint_names"]), z["joint_parents"], z["joint_offsets"]
        channels = [tuple(str(c).split()) for c in z["joint_channels"]]
        motion, times, valid = z["channels"], z["lidar_time_s"], z["valid"].astype(bool)
    except (OSError, ValueError, KeyError) as exc:
        raise file_error(path, f"not a resampled mocap file ({exc})") from None
    joints = [Joint(str(n), int(p), np.asarray(o, float), c) for n, p, o, c in zip(names, parents, offsets, channels)]
    if motion.shape != (len(times), sum(len(c) for c in channels)):
        raise file_error(path, f"channels: shape {motion.shape} does not fit {len(times)} frames of {len(joints)} joints")
    dt = float(np.median(np.diff(times))) if len(times) > 1 else 0.05
    return Bvh(joints, dt, np.asarray(motion, float), str(path)), np.asarray(times, float), valid


def rest_joints(body: BodyModel, betas: np.ndarray) -> np.ndarray:
    """(24, 3) rest joints J(beta) of the body model, linear in beta."""
    b = torch.as_tensor(betas, dtype=body.dtype)
    return (body.j_template + (b @ body.j_shapedirs).view(24, 3)).double().numpy()


def fit_betas_to_skeleton(bvh: Bvh, body: BodyModel) -> tuple[np.ndarray, float]:
    """Shape coefficients whose SMPL bone lengths match the suit's (the suit is sized to its performer): least
    squares of |J_k(beta) - J_parent(beta)| - L_k over the mapped bones, with a small prior towards the mean shape.
    Returns the betas and the RMS bone-length residual (m). Bone lengths, not positions: rest poses differ."""
    skeleton = detect_skeleton(bvh)
    if not isinstance(skeleton.scale, float):
        return np.zeros(body.num_betas), float("nan")  # a file in unknown units has no length to fit
    rest = rest_positions(bvh) * skeleton.scale
    src = {k: bvh.index(skeleton.smpl_to_source[n]) for k, n in enumerate(JOINT_NAMES) if n in skeleton.smpl_to_source}
    bones = [(k, PARENTS[k]) for k in range(1, 24) if k in src and PARENTS[k] in src]
    target = np.array([np.linalg.norm(rest[src[k]] - rest[src[p]]) for k, p in bones])
    j_t = body.j_template.double().numpy()
    j_s = body.j_shapedirs.double().numpy().reshape(body.num_betas, 24, 3)
    child, parent = np.array([k for k, _ in bones]), np.array([p for _, p in bones])

    def residual(beta):
        j = j_t + np.einsum("s,sjc->jc", beta, j_s)
        return np.concatenate([np.linalg.norm(j[child] - j[parent], axis=1) - target, BETA_PRIOR_M * beta])

    sol = least_squares(residual, np.zeros(body.num_betas))
    return sol.x, float(np.sqrt(np.mean(sol.fun[:len(bones)] ** 2)))


def suit_smpl(bvh: Bvh, body: BodyModel, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """SMPL poses (F, 72) and translations (F, 3) in the suit's own Y-up frame (metres)."""
    motion = bvh_to_smpl(bvh, rest_joints(body, betas))
    return motion.poses, motion.trans


def place(poses: np.ndarray, trans: np.ndarray, w_T_s: np.ndarray, pelvis_rest: np.ndarray):
    """SMPL bodies moved rigidly by w_T_s: the rotation folded into the global orientation, the translation taken
    about the pelvis rest joint (SMPL rotates about it)."""
    r, t = w_T_s[:3, :3], w_T_s[:3, 3]
    out = poses.copy()
    out[:, :3] = (Rotation.from_matrix(r) * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    return out, (trans + pelvis_rest) @ r.T + t - pelvis_rest


def joints_and_rotations(body: BodyModel, poses: np.ndarray, trans: np.ndarray, betas: np.ndarray):
    """Forward kinematics of the body model: posed joints (F, 24, 3) and global joint rotations (F, 24, 3, 3);
    the head's is R_H of paper eq. 6 (the product of its parents' rotations down the SMPL chain)."""
    joints, rots = [], []
    b = torch.as_tensor(betas, dtype=body.dtype)
    with torch.no_grad():
        for s in range(0, len(poses), CHUNK):
            o = body(torch.as_tensor(poses[s:s + CHUNK], dtype=body.dtype), b,
                     torch.as_tensor(trans[s:s + CHUNK], dtype=body.dtype))
            joints.append(o.joints.double().numpy())
            rots.append(o.joint_rotations.double().numpy())
    return np.concatenate(joints), np.concatenate(rots)
