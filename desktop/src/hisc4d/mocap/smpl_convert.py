"""BVH motion (PN Studio, Axis Neuron, CMU, 100STYLE, DAZ, ...) to SMPL pose and translation, and back.

The conversion copies GLOBAL rotations with a rest-pose correction: SMPL's rest skeleton and the BVH's differ in
bone directions (and the BVH may face another way), so each SMPL joint k gets
    G_smpl[k] = A G_bvh[s(k)] A^T C_k,
where s(k) is its source joint (common/config/bvh_skeletons.json), A turns the BVH's rest frame into SMPL's
(left +X, up +Y, forward +Z) and C_k turns SMPL's rest bone from k to its child onto the BVH's, built down the
tree so that twist is inherited from the parent. The BVH's rest pose then converts to exactly its own posture,
and every mapped bone points where the BVH bone points. Local SMPL rotations follow as G[parent]^T G[k].
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.body.model_file import JOINT_NAMES, PARENTS
from hisc4d.errors import HiscError, file_error
from hisc4d.mocap.bvh import Bvh, forward_kinematics
from hisc4d.paths import COMMON_DIR

SKELETONS_FILE = COMMON_DIR / "config" / "bvh_skeletons.json"
HEIGHT_FOR_SCALE = 1.70  # metres from the feet to the head joint, for files in unknown units
# The child whose direction defines each SMPL joint's bone (joints without one keep their parent's correction).
BONE_CHILD = {
    "pelvis": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head",
    "left_hip": "left_knee", "right_hip": "right_knee", "left_knee": "left_ankle", "right_knee": "right_ankle",
    "left_ankle": "left_foot", "right_ankle": "right_foot", "left_collar": "left_shoulder",
    "right_collar": "right_shoulder", "left_shoulder": "left_elbow", "right_shoulder": "right_elbow",
    "left_elbow": "left_wrist", "right_elbow": "right_wrist",
}


@dataclass(frozen=True)
class SkeletonMap:
    name: str
    scale: float | str
    smpl_to_source: dict[str, str]  # SMPL joint name -> BVH joint name


@dataclass
class SmplMotion:
    poses: np.ndarray       # (N, 72) axis-angle, SMPL joint order
    trans: np.ndarray       # (N, 3) metres
    frame_rate: float
    skeleton: str
    scale: float            # metres per BVH unit used


def load_skeleton_maps(path: Path = SKELETONS_FILE) -> list[SkeletonMap]:
    doc = json.loads(path.read_text())
    return [SkeletonMap(s["name"], s["scale"], dict(s["map"])) for s in doc["skeletons"]]


def detect_skeleton(bvh: Bvh, maps: list[SkeletonMap] | None = None) -> SkeletonMap:
    doc = json.loads(SKELETONS_FILE.read_text())
    names = set(bvh.names)
    for entry, m in zip(doc["skeletons"], maps or load_skeleton_maps()):
        if set(entry["detect"]) <= names:
            missing = [v for v in m.smpl_to_source.values() if v not in names]
            if missing:
                raise file_error(bvh.path, f"looks like a {m.name} skeleton but lacks {', '.join(missing)}")
            return m
    raise file_error(bvh.path, f"unknown skeleton (joints {', '.join(bvh.names[:6])}, ...): add a map to "
                               f"{SKELETONS_FILE.name} or pass one")


def rest_positions(bvh: Bvh) -> np.ndarray:
    """(J, 3) joint positions of the BVH's own rest pose (OFFSETs only, no rotation), file units."""
    pos = np.zeros((len(bvh.joints), 3))
    for i, j in enumerate(bvh.joints):
        pos[i] = j.offset if j.parent < 0 else pos[j.parent] + j.offset
    return pos - pos[0]


def _frame(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation whose columns are the body's left, up and forward axes, from two rough directions."""
    up = up / np.linalg.norm(up)
    left = left - up * (left @ up)
    left = left / np.linalg.norm(left)
    return np.stack([left, up, np.cross(left, up)], axis=1)


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation turning direction a onto direction b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c)).as_matrix()


@dataclass(frozen=True)
class _Setup:
    source: list[int | None]      # BVH joint index per SMPL joint, None when unmapped
    alignment: np.ndarray         # A: BVH rest frame -> SMPL frame
    corrections: np.ndarray       # (24, 3, 3) C_k
    scale: float


def _setup(bvh: Bvh, skeleton: SkeletonMap, smpl_rest_joints: np.ndarray) -> _Setup:
    source = [bvh.index(skeleton.smpl_to_source[n]) if n in skeleton.smpl_to_source else None for n in JOINT_NAMES]
    rest = rest_positions(bvh)
    idx = {n: source[i] for i, n in enumerate(JOINT_NAMES)}

    def src(name):
        return rest[idx[name]]

    left = src("left_hip") - src("right_hip")
    up = src("neck") - src("pelvis")
    alignment = _frame(left, up).T  # BVH directions -> SMPL's (left X, up Y, forward Z)
    if skeleton.scale == "height":
        feet = (src("left_ankle") + src("right_ankle")) / 2
        scale = HEIGHT_FOR_SCALE / float(np.linalg.norm(src("head") - feet) + 1e-12) * 0.92
    else:
        scale = float(skeleton.scale)
    corrections = np.zeros((24, 3, 3))
    for k, name in enumerate(JOINT_NAMES):
        parent_c = corrections[PARENTS[k]] if PARENTS[k] >= 0 else np.eye(3)
        child = BONE_CHILD.get(name)
        if k == 0 or child is None or source[k] is None or idx.get(child) is None:
            corrections[k] = parent_c
            continue
        smpl_dir = smpl_rest_joints[JOINT_NAMES.index(child)] - smpl_rest_joints[k]
        bvh_dir = alignment @ (src(child) - src(name))
        if np.linalg.norm(bvh_dir) < 1e-9 or np.linalg.norm(smpl_dir) < 1e-9:
            corrections[k] = parent_c  # a zero-length bone has no direction to match
            continue
        corrections[k] = _min_rotation(parent_c @ smpl_dir, bvh_dir) @ parent_c
    return _Setup(source, alignment, corrections, scale)


def bvh_to_smpl(bvh: Bvh, smpl_rest_joints: np.ndarray, skeleton: SkeletonMap | None = None) -> SmplMotion:
    """SMPL pose (N, 72) and translation (N, 3) of every frame; smpl_rest_joints (24, 3) are the body model's."""
    skeleton = skeleton or detect_skeleton(bvh)
    s = _setup(bvh, skeleton, smpl_rest_joints)
    pose = forward_kinematics(bvh, scale=s.scale)
    a = s.alignment
    n = bvh.frame_count
    glob = np.zeros((n, 24, 3, 3))
    for k in range(24):
        if s.source[k] is None:
            glob[:, k] = glob[:, PARENTS[k]] if k else np.eye(3)
            continue
        g = pose.rotations[:, s.source[k]]
        glob[:, k] = a @ g @ a.T @ s.corrections[k]
    local = glob.copy()
    for k in range(1, 24):
        local[:, k] = np.swapaxes(glob[:, PARENTS[k]], 1, 2) @ glob[:, k]
    poses = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_rotvec().reshape(n, 72)
    pelvis = pose.positions[:, s.source[0]] @ a.T
    trans = pelvis - smpl_rest_joints[0]
    return SmplMotion(poses, trans, bvh.frame_rate, skeleton.name, s.scale)


def smpl_to_bvh(poses: np.ndarray, trans: np.ndarray, template: Bvh, smpl_rest_joints: np.ndarray,
                skeleton: SkeletonMap | None = None) -> Bvh:
    """The motion on the template's skeleton (its hierarchy, offsets and channel orders): BVH joints that SMPL
    does not drive keep their parent's orientation."""
    skeleton = skeleton or detect_skeleton(template)
    s = _setup(template, skeleton, smpl_rest_joints)
    n = poses.shape[0]
    local = Rotation.from_rotvec(poses.reshape(-1, 3)).as_matrix().reshape(n, 24, 3, 3)
    glob = local.copy()
    for k in range(1, 24):
        glob[:, k] = glob[:, PARENTS[k]] @ local[:, k]
    a = s.alignment
    owner = {src: k for k, src in enumerate(s.source) if src is not None}
    g_bvh = np.zeros((n, len(template.joints), 3, 3))
    for i, j in enumerate(template.joints):
        if i in owner:
            k = owner[i]
            g_bvh[:, i] = a.T @ glob[:, k] @ s.corrections[k].T @ a
        else:
            g_bvh[:, i] = g_bvh[:, j.parent] if j.parent >= 0 else np.eye(3)
    motion = np.zeros((n, template.channel_count))
    root_pos = (trans + smpl_rest_joints[0]) @ a / s.scale
    col = 0
    for i, j in enumerate(template.joints):
        loc = g_bvh[:, i] if j.parent < 0 else np.swapaxes(g_bvh[:, j.parent], 1, 2) @ g_bvh[:, i]
        order = j.rotation_order
        euler = Rotation.from_matrix(loc).as_euler(order, degrees=True) if order else np.zeros((n, 0))
        rot_k = 0
        for c in j.channels:
            if c.endswith("position"):
                axis = "XYZ".index(c[0])
                motion[:, col] = root_pos[:, axis] if j.parent < 0 else j.offset[axis]
            else:
                motion[:, col] = euler[:, rot_k]
                rot_k += 1
            col += 1
    return Bvh(template.joints, template.frame_time, motion, "<smpl>")


def smpl_rest_joints_of(model) -> np.ndarray:
    """(24, 3) rest joints of a hisc4d.body ModelFile at mean shape."""
    return model.j_regressor @ model.v_template


def check_frame_rate(bvh: Bvh) -> None:
    if not 1.0 <= bvh.frame_rate <= 1000.0:
        raise HiscError(f"{bvh.path}: frame rate {bvh.frame_rate:.3f} Hz is not a motion capture rate")
