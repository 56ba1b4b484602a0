"""Scripted motion of the two people of a simulated capture, and what the inertial suit reports of it.

Protocol (HiSC4D, Sections 4.1-4.2): both stand in A-pose by the marker, the wearer facing the marker direction and
the second person 5 m ahead facing the same way; the wearer jumps in place; both walk the route (the second person
leading, later side by side, with greeting waves) and come back to the start; the wearer jumps again.

Motion sources: the 100STYLE forward walk ("The 100STYLE Dataset - Ian Mason") looped as a gait cycle and re-timed
to the path speed, and two two-footed jumps of CMU clip 49_03 ("The data used in this project was obtained from
mocap.cs.cmu.edu. The database was created with funding from NSF EIA-0196217."); A-pose and waves are procedural.

Feet: the root's horizontal motion is not taken from the clips but follows from the stance foot, which is held
fixed on the ground (its lowest sole vertex keeps its world position from frame to frame); the root height puts
the lower foot's sole on `floor_height`, and a two-bone leg IK lifts the other foot onto its own ground (steps,
slopes). World: metres, Z up; SMPL (Y up) is placed with R_WORLD_SMPL folded into pose[:3] and trans.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from hisc4d.body.model_file import JOINT_NAMES, PARENTS
from hisc4d.mocap.bvh import Bvh, Joint, read_bvh
from hisc4d.mocap.smpl_convert import bvh_to_smpl, detect_skeleton, smpl_to_bvh
from hisc4d.paths import shared_data_dir

R_WORLD_SMPL = Rotation.from_euler("x", 90, degrees=True).as_matrix()  # SMPL +Y -> world +Z, +Z -> world -Y
WALK_CLIP = "walk_100style_neutral_fw.bvh"
JUMP_CLIP = "jump_cmu_49_03.bvh"
JUMP_APEXES_S = (2.0, 9.5)  # two-footed jumps of the clip used for the start and the end jump
JUMP_HALF_WINDOW_S = 1.1
CONTACT_HEIGHT = 0.03       # m above the ground: a sole this low and this slow is standing
CONTACT_SPEED = 0.35        # m/s
SWING_CLEARANCE = 0.02     # m: the least toe clearance of a swinging foot over the floor
MAX_PIN = 0.12             # m a standing foot is held against what the blended pose wants
TOE_SUBSAMPLE = 1          # every toe vertex: a step edge under the foot can catch any one of them
A_POSE_ARM_DROP_DEG = 45.0
J = {name: i for i, name in enumerate(JOINT_NAMES)}
LEGS = {"left": (J["left_hip"], J["left_knee"], J["left_ankle"]),
        "right": (J["right_hip"], J["right_knee"], J["right_ankle"])}
SIDES = ("left", "right")


# ---------------------------------------------------------------------------------------------------------------
# small rotation helpers

def rot_z(yaw) -> np.ndarray:
    yaw = np.asarray(yaw, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.zeros(yaw.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1], out[..., 2, 2] = c, -s, s, c, 1.0
    return out


def _quat(mats: np.ndarray) -> np.ndarray:
    shape = mats.shape[:-2]
    return Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_quat().reshape(shape + (4,))


def _mats(quats: np.ndarray) -> np.ndarray:
    shape = quats.shape[:-1]
    return Rotation.from_quat(quats.reshape(-1, 4)).as_matrix().reshape(shape + (3, 3))


def _nlerp(q0: np.ndarray, q1: np.ndarray, w) -> np.ndarray:
    """Normalised linear quaternion blend (close to slerp for the small steps between frames and poses)."""
    w = np.asarray(w, dtype=float)[..., None]
    while w.ndim < q0.ndim:
        w = w[..., None, :]
    q1 = np.where((q0 * q1).sum(-1, keepdims=True) < 0, -q1, q1)
    q = (1 - w) * q0 + w * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(M, 3, 3) smallest rotations turning directions a onto b (never opposite here: small IK corrections)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    v = np.cross(a, b)
    c = (a * b).sum(-1)
    k = np.zeros(a.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return np.eye(3) + k + k @ k / (1 + c)[..., None, None]


def _smoothstep(x) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x.copy()
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, np.ones(n) / n, mode="valid")


def _ramp(t: np.ndarray, start: float, end: float, rise: float) -> np.ndarray:
    """0 outside [start, end], 1 inside, with smooth ramps of `rise` seconds inside the interval."""
    return _smoothstep((t - start) / rise) * _smoothstep((end - t) / rise)


# ---------------------------------------------------------------------------------------------------------------
# the body: shaped rest joints, forward kinematics and the sole vertices

@dataclass
class ShapedBody:
    """Rest joints and the heel/toe vertices of one person's shape, for numpy kinematics of many frames."""
    betas: np.ndarray
    joints: np.ndarray                    # (24, 3) rest joints, SMPL axes
    sole_rest: dict[str, np.ndarray]      # side -> (S, 3) rest vertices of the heel and (subsampled) toe sets
    sole_weights: dict[str, np.ndarray]   # side -> (S, Jsel) skinning weights over sole_joints
    sole_joints: dict[str, np.ndarray]    # side -> joint indices that move the sole

    @classmethod
    def of(cls, body, betas: np.ndarray) -> "ShapedBody":
        model = body.model
        nb = len(betas)
        v_shaped = model.v_template + model.shapedirs[..., :nb] @ betas
        joints = model.j_regressor @ v_shaped
        rest, weights, sel = {}, {}, {}
        for side in SIDES:
            idx = np.concatenate([body.regions.heel[side], body.regions.toe[side][::TOE_SUBSAMPLE]])
            w = model.weights[idx]
            used = np.flatnonzero(w.max(axis=0) > 1e-4)
            rest[side], sel[side] = v_shaped[idx], used
            weights[side] = w[:, used] / w[:, used].sum(axis=1, keepdims=True)
        return cls(np.asarray(betas, float), joints, rest, weights, sel)


def forward_kinematics(local: np.ndarray, pelvis: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations (N, 24, 3, 3) and joint positions (N, 24, 3) from local rotations and the pelvis position."""
    glob = np.empty_like(local)
    pos = np.empty(local.shape[:2] + (3,))
    glob[:, 0], pos[:, 0] = local[:, 0], pelvis
    for k in range(1, 24):
        p = PARENTS[k]
        glob[:, k] = glob[:, p] @ local[:, k]
        pos[:, k] = pos[:, p] + glob[:, p] @ (joints[k] - joints[p])
    return glob, pos


def sole_points(shape: ShapedBody, glob: np.ndarray, pos: np.ndarray) -> dict[str, np.ndarray]:
    """side -> (N, S, 3) linear-blend-skinned heel and toe vertices (the open model has no pose blend shapes)."""
    out = {}
    for side in SIDES:
        v = np.zeros((glob.shape[0],) + shape.sole_rest[side].shape)
        for col, j in enumerate(shape.sole_joints[side]):
            moved = np.swapaxes(glob[:, j] @ (shape.sole_rest[side] - shape.joints[j]).T, 1, 2) + pos[:, j, None]
            v += shape.sole_weights[side][None, :, col, None] * moved
        out[side] = v
    return out


# ---------------------------------------------------------------------------------------------------------------
# motion sources in a heading-free local frame (Z up, facing +X, pelvis above the origin)

@dataclass
class LocalClip:
    """Motion with its heading and horizontal root motion removed: what the feet and the path decide is left out."""
    root: np.ndarray        # (F, 4) pelvis orientation quaternions in the local Z-up frame
    body: np.ndarray        # (F, 23, 4) local rotations of joints 1..23
    height: np.ndarray      # (F,) pelvis height above the clip's ground
    contact: np.ndarray     # (F, 2) left, right sole on the ground
    rate: float
    stride: float = 0.0     # m of forward travel over the clip (gait cycles)
    cycles: int = 1
    left_swing_phase: float = 0.0  # clip phase (0-1) in the middle of the left foot's first swing


def gait_phase(speed: np.ndarray, rate: float, gait: "LocalClip") -> np.ndarray:
    """Gait phase for a speed profile: it starts and ends in the middle of a left swing, so that walking starts
    and stops with the right foot standing and the left one stepping (the stride is stretched by < 1/cycles)."""
    travel = np.cumsum(speed) / rate
    per_swing = 1.0 / gait.cycles
    total = travel[-1] / gait.stride
    swings = max(1.0, np.round(total / per_swing)) * per_swing
    return gait.left_swing_phase + travel / gait.stride * (swings / max(total, 1e-9))


def _clip_to_local(poses: np.ndarray, trans: np.ndarray, rate: float, shape: ShapedBody,
                   heading: float) -> LocalClip:
    n = poses.shape[0]
    local = Rotation.from_rotvec(poses.reshape(-1, 3)).as_matrix().reshape(n, 24, 3, 3)
    local[:, 0] = rot_z(-heading) @ R_WORLD_SMPL @ local[:, 0]
    pelvis = (trans + shape.joints[0]) @ R_WORLD_SMPL.T
    glob, pos = forward_kinematics(local, pelvis @ rot_z(-heading).T, shape.joints)
    soles = sole_points(shape, glob, pos)
    lowest = np.stack([soles[s][..., 2].min(axis=1) for s in SIDES], axis=1)
    ground = np.percentile(lowest.min(axis=1), 2)
    contact = np.zeros((n, 2), bool)
    for i, s in enumerate(SIDES):
        v = soles[s][..., 2].argmin(axis=1)
        xy = soles[s][np.arange(n), v, :2]
        prev = soles[s][np.maximum(np.arange(n) - 1, 0), v, :2]
        speed = np.linalg.norm(xy - prev, axis=1) * rate
        speed[0] = speed[1] if n > 1 else 0.0
        contact[:, i] = (lowest[:, i] - ground < CONTACT_HEIGHT) & (speed < CONTACT_SPEED)
    return LocalClip(_quat(local[:, 0]), _quat(local[:, 1:]), pelvis[:, 2] - ground, contact, rate)


def _facing(poses: np.ndarray) -> np.ndarray:
    """World yaw of the pelvis's forward direction, per frame."""
    fwd = Rotation.from_rotvec(poses[:, :3]).as_matrix()[:, :, 2] @ R_WORLD_SMPL.T
    return np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))


def gait_cycle(body, shape: ShapedBody, cycles: int = 2) -> LocalClip:
    """A straight, steady stretch of `cycles` left-heel-strike cycles of the 100STYLE walk, made seamless."""
    motion = bvh_to_smpl(read_bvh(shared_data_dir() / "mocap" / WALK_CLIP), shape.joints)
    whole = _clip_to_local(motion.poses, motion.trans, motion.frame_rate, shape, 0.0)
    strikes = np.flatnonzero(whole.contact[1:, 0] & ~whole.contact[:-1, 0]) + 1
    yaw = _facing(motion.poses)
    best, best_score = None, np.inf
    for a, b in zip(strikes[:-cycles], strikes[cycles:]):
        period = (b - a) / motion.frame_rate / cycles
        if not 0.8 <= period <= 1.6:
            continue
        score = np.ptp(yaw[a:b + 1])
        if score < best_score:
            best, best_score = (a, b), score
    if best is None:
        raise RuntimeError(f"{WALK_CLIP}: no steady gait cycle found")
    a, b = best
    travel = (motion.trans[b] - motion.trans[a]) @ R_WORLD_SMPL.T
    heading = float(np.arctan2(travel[1], travel[0]))
    clip = _clip_to_local(motion.poses[a:b + 1], motion.trans[a:b + 1], motion.frame_rate, shape, heading)
    u = np.linspace(0.0, 1.0, b - a + 1)
    # spread the small mismatch between the cycle's last and first frame over the cycle, so that it loops
    for arr in (clip.root, clip.body):
        err = Rotation.from_quat(arr[-1].reshape(-1, 4)) * Rotation.from_quat(arr[0].reshape(-1, 4)).inv()
        rv = err.as_rotvec()
        for f in range(arr.shape[0]):
            fix = Rotation.from_rotvec(-u[f] * rv)
            arr[f] = (fix * Rotation.from_quat(arr[f].reshape(-1, 4))).as_quat().reshape(arr[f].shape)
    clip.height = clip.height - u * (clip.height[-1] - clip.height[0])
    drop = slice(0, -1)  # the last frame equals the first now
    left_up = np.flatnonzero(~clip.contact[:-1, 0])
    run = left_up[:np.argmax(np.diff(np.r_[left_up, 10 ** 9]) > 1) + 1]
    swing_phase = float(run.mean() / (b - a)) if run.size else 0.0
    return LocalClip(clip.root[drop], clip.body[drop], clip.height[drop], clip.contact[drop], clip.rate,
                     float(np.linalg.norm(travel[:2])), cycles, swing_phase)


def jump_clip(shape: ShapedBody, apex_s: float) -> tuple[LocalClip, float]:
    """A two-footed jump of the CMU clip around `apex_s`, and the apex's time from the window start."""
    motion = bvh_to_smpl(read_bvh(shared_data_dir() / "mocap" / JUMP_CLIP), shape.joints)
    rate = motion.frame_rate
    near = slice(int((apex_s - 0.4) * rate), int((apex_s + 0.4) * rate))
    apex = near.start + int(np.argmax(motion.trans[near, 1]))
    half = int(JUMP_HALF_WINDOW_S * rate)
    window = slice(apex - half, apex + half + 1)
    heading = float(np.mean(_facing(motion.poses[window])))
    clip = _clip_to_local(motion.poses[window], motion.trans[window], rate, shape, heading)
    return clip, half / rate


def _sample(clip: LocalClip, frame: np.ndarray, cyclic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Root, body, height and contact at fractional clip frames."""
    f = clip.root.shape[0]
    i0 = np.floor(frame).astype(int)
    w = frame - i0
    if cyclic:
        i0, i1 = i0 % f, (i0 + 1) % f
    else:
        i0 = np.clip(i0, 0, f - 1)
        i1 = np.clip(i0 + 1, 0, f - 1)
    root = _nlerp(clip.root[i0], clip.root[i1], w)
    body = _nlerp(clip.body[i0], clip.body[i1], w[:, None])
    height = (1 - w) * clip.height[i0] + w * clip.height[i1]
    contact = np.where(w[:, None] < 0.5, clip.contact[i0], clip.contact[i1])
    return root, body, height, contact


def a_pose(n: int, shape: ShapedBody) -> LocalClip:
    """Standing straight, arms about 45 degrees down, facing +X."""
    rotvec = np.zeros((24, 3))
    rotvec[J["left_shoulder"], 2] = -np.radians(A_POSE_ARM_DROP_DEG)
    rotvec[J["right_shoulder"], 2] = np.radians(A_POSE_ARM_DROP_DEG)
    local = Rotation.from_rotvec(rotvec).as_matrix()[None]
    local[:, 0] = rot_z(np.pi / 2) @ R_WORLD_SMPL
    glob, pos = forward_kinematics(local, np.zeros((1, 3)), shape.joints)
    soles = sole_points(shape, glob, pos)
    height = -min(soles[s][..., 2].min() for s in SIDES)
    q = _quat(local)
    return LocalClip(np.repeat(q[:, 0], n, 0), np.repeat(q[:, 1:], n, 0), np.full(n, height),
                     np.ones((n, 2), bool), 0.0)


def wave_pose(t: np.ndarray) -> np.ndarray:
    """(N, 3, 4) local rotations of the right shoulder, elbow and wrist of a greeting wave (hand above the head)."""
    n = len(t)
    shoulder = np.tile([0.0, 0.0, -np.radians(55.0)], (n, 1))
    elbow = np.zeros((n, 3))
    elbow[:, 2] = -np.radians(60.0 + 25.0 * np.sin(2 * np.pi * 2.0 * t))  # forearm swings in the frontal plane
    wrist = np.zeros((n, 3))
    out = np.stack([shoulder, elbow, wrist], axis=1)
    return Rotation.from_rotvec(out.reshape(-1, 3)).as_quat().reshape(n, 3, 4)


WAVE_JOINTS = (J["right_shoulder"], J["right_elbow"], J["right_wrist"])


# ---------------------------------------------------------------------------------------------------------------
# the route

class Path2D:
    """A polyline on the floor, by arc length."""

    def __init__(self, points_xy: np.ndarray, z: np.ndarray | None = None):
        keep = np.r_[True, np.linalg.norm(np.diff(points_xy, axis=0), axis=1) > 1e-6]
        self.points = np.asarray(points_xy, float)[keep]
        self.z = np.zeros(len(self.points)) if z is None else np.asarray(z, float)[keep]
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self.s = np.r_[0.0, np.cumsum(seg)]
        self.length = float(self.s[-1])

    def at(self, s: np.ndarray) -> np.ndarray:
        s = np.clip(s, 0.0, self.length)
        return np.stack([np.interp(s, self.s, self.points[:, i]) for i in range(2)], axis=-1)

    def height(self, s: np.ndarray) -> np.ndarray:
        """The route's floor height at s (which storey a point of a multi-storey scene is on)."""
        return np.interp(np.clip(s, 0.0, self.length), self.s, self.z)

    def normal(self, s: np.ndarray) -> np.ndarray:
        """Left normal of the segment at s."""
        seg = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, len(self.s) - 2)
        d = self.points[seg + 1] - self.points[seg]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return np.stack([-d[..., 1], d[..., 0]], axis=-1)


# ---------------------------------------------------------------------------------------------------------------
# one person: local pose stream -> placed on the floor

@dataclass
class PersonScript:
    """Per frame: weights of the sources, the gait phase, where to go, and which way to face when standing."""
    gait_weight: np.ndarray
    gait_phase: np.ndarray       # cycles (fractional)
    jump_weight: np.ndarray
    jump_frame: np.ndarray       # fractional jump-clip frames
    jump_clip_index: np.ndarray  # which jump clip (0 start, 1 end), -1 none
    wave_weight: np.ndarray
    target_xy: np.ndarray        # (N, 2) where the person should be
    level_z: np.ndarray          # (N,) the route's floor height there, for floor queries on several storeys
    start_xy: np.ndarray
    start_yaw: float


@dataclass
class PersonMotion:
    name: str
    poses: np.ndarray        # (N, 72) axis-angle, world placement folded into pose[:3]
    trans: np.ndarray        # (N, 3) m
    betas: np.ndarray        # (10,)
    contact: np.ndarray      # (N, 2) left, right foot standing
    sole_height: np.ndarray  # (N, 2) lowest sole vertex height above the floor under it, per foot
    sole_z: np.ndarray       # (N, 2) world height of each foot's lowest sole vertex
    pelvis: np.ndarray       # (N, 3) pelvis joint position, world
    yaw: np.ndarray          # (N,) heading the person walks along


@dataclass
class TwoPersonMotion:
    wearer: PersonMotion
    second: PersonMotion
    rate_hz: float
    times_s: np.ndarray
    start_jump_apex_s: float
    end_jump_apex_s: float
    events: dict[str, tuple[float, float]] = field(default_factory=dict)  # name -> (start s, end s)


def _compose(script: PersonScript, stand: LocalClip, gait: LocalClip, jumps: list[LocalClip], t: np.ndarray):
    n = len(t)
    root, body, height = stand.root.copy(), stand.body.copy(), stand.height.copy()
    contact = stand.contact.copy()
    g_root, g_body, g_height, g_contact = _sample(gait, script.gait_phase * gait.root.shape[0], cyclic=True)
    w = script.gait_weight
    root, body = _nlerp(root, g_root, w), _nlerp(body, g_body, w[:, None])
    height = (1 - w) * height + w * g_height
    # while walking starts or stops the gait says which foot stands: the other one steps (the stand pose has both)
    contact = np.where(w[:, None] > 0.02, g_contact, contact)
    for k, clip in enumerate(jumps):
        on = script.jump_clip_index == k
        if not on.any():
            continue
        j_root, j_body, j_height, j_contact = _sample(clip, script.jump_frame[on], cyclic=False)
        w = script.jump_weight[on]
        root[on], body[on] = _nlerp(root[on], j_root, w), _nlerp(body[on], j_body, w[:, None])
        height[on] = (1 - w) * height[on] + w * j_height
        contact[on] = np.where(w[:, None] > 0.5, j_contact, contact[on])
    wave = wave_pose(t)
    for col, joint in enumerate(WAVE_JOINTS):
        body[:, joint - 1] = _nlerp(body[:, joint - 1], wave[:, col], script.wave_weight)
    local = np.concatenate([_mats(root)[:, None], _mats(body)], axis=1)
    return local, height, contact


def _steer_and_lock(local_soles: dict[str, np.ndarray], contact: np.ndarray, script: PersonScript, rate: float,
                    moving: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading (pursuit of the target 1 s ahead) and root xy that keeps the standing foot's lowest vertex fixed."""
    n = contact.shape[0]
    dt = 1.0 / rate
    lookahead = int(round(1.0 * rate))
    max_turn = np.radians(120.0) * dt
    yaw = np.empty(n)
    root = np.empty((n, 2))
    yaw[0], root[0] = script.start_yaw, script.start_xy
    lowest = np.stack([local_soles[s][..., 2].min(axis=1) for s in SIDES], axis=1)
    lowest_vertex = np.stack([local_soles[s][..., 2].argmin(axis=1) for s in SIDES], axis=1)
    sole_xy = [local_soles[s][..., :2] for s in SIDES]
    for f in range(1, n):
        want = yaw[f - 1]
        if moving[f]:
            to = script.target_xy[min(f + lookahead, n - 1)] - root[f - 1]
            if np.hypot(*to) > 0.3:
                want = np.arctan2(to[1], to[0])
        standing = [i for i in range(2) if contact[f, i] and contact[f - 1, i]]
        # people turn while on one foot: turning on two would drag the other foot round the standing one
        limit = max_turn if len(standing) < 2 else max_turn * 0.1
        turn = (want - yaw[f - 1] + np.pi) % (2 * np.pi) - np.pi
        yaw[f] = yaw[f - 1] + np.clip(turn, -limit, limit)
        if not standing:
            root[f] = root[f - 1]  # in the air: a jump in place
            continue
        foot = min(standing, key=lambda i: lowest[f, i])
        v = lowest_vertex[f, foot]
        c0, s0 = np.cos(yaw[f - 1]), np.sin(yaw[f - 1])
        c1, s1 = np.cos(yaw[f]), np.sin(yaw[f])
        p0, p1 = sole_xy[foot][f - 1, v], sole_xy[foot][f, v]
        root[f] = root[f - 1] + np.array([c0 * p0[0] - s0 * p0[1], s0 * p0[0] + c0 * p0[1]]) \
            - np.array([c1 * p1[0] - s1 * p1[1], s1 * p1[0] + c1 * p1[1]])
    return yaw, root


def floor_under(floor_height, xy: np.ndarray, level_z: np.ndarray) -> np.ndarray:
    """floor_height at (N, S, 2) points; a callable taking a third argument gets the route's floor height near
    each point (N,), so that a multi-storey scene answers for the right storey."""
    x, y = xy[..., 0].ravel(), xy[..., 1].ravel()
    if _takes_level(floor_height):
        z = floor_height(x, y, np.repeat(level_z, xy.shape[1]))
    else:
        z = floor_height(x, y)
    return np.asarray(z, float).reshape(xy.shape[:2])


def _takes_level(floor_height) -> bool:
    try:
        params = inspect.signature(floor_height).parameters.values()
    except (TypeError, ValueError):
        return False
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    return len(positional) >= 3 or any(p.kind == p.VAR_POSITIONAL for p in params)


def _foot_grounds(world_soles: dict[str, np.ndarray], local_z: dict[str, np.ndarray], contact: np.ndarray,
                  floor_height, level_z: np.ndarray) -> np.ndarray:
    """(N, 2) how far each foot must be raised: standing, so that no sole vertex is under the floor; swinging, a
    smooth blend between its take-off and landing lifts, with a bump that clears what the floor does in between."""
    n = contact.shape[0]
    lift = np.zeros((n, 2))
    for i, s in enumerate(SIDES):
        floor = floor_under(floor_height, world_soles[s], level_z)
        need = (floor - local_z[s]).max(axis=1)
        clear = need + SWING_CLEARANCE
        on = contact[:, i]
        lift[:, i] = need
        if on.all() or not on.any():
            continue
        edges = np.flatnonzero(np.diff(on.astype(int)))
        starts = [0] if not on[0] else []
        starts += [e + 1 for e in edges if on[e] and not on[e + 1]]
        for a in starts:
            after = np.flatnonzero(on[a:])
            b = a + after[0] if after.size else n
            before_lift = need[a - 1] if a > 0 else need[b]
            after_lift = need[b] if b < n else before_lift
            u = (np.arange(a, b) - a + 1) / (b - a + 1)
            base = before_lift + (after_lift - before_lift) * _smoothstep(u)
            bump = max(0.0, float((clear[a:b] - base).max()))
            swing = base + bump * np.sin(np.pi * u)
            # never into the floor; the clearance margin comes within a few frames of lift-off and touch-down
            k = np.arange(b - a)
            ease = np.minimum(1.0, np.minimum(k + 1, b - a - k) / 4.0)
            lift[a:b, i] = np.maximum(swing, need[a:b] + SWING_CLEARANCE * ease)
    return lift


def _leg_ik(local: np.ndarray, pelvis: np.ndarray, joints: np.ndarray, move_by: np.ndarray) -> None:
    """Move each ankle by move_by (N, 2, 3), world, keeping its global orientation (in place on `local`)."""
    glob, pos = forward_kinematics(local, pelvis, joints)
    for i, side in enumerate(SIDES):
        h, k, a = LEGS[side]
        sel = np.abs(move_by[:, i]).max(axis=1) > 1e-5
        if not sel.any():
            continue
        hip, knee, ankle = pos[sel, h], pos[sel, k], pos[sel, a]
        target = ankle + move_by[sel, i]
        thigh = np.linalg.norm(joints[k] - joints[h])
        shin = np.linalg.norm(joints[a] - joints[k])
        reach = target - hip
        dist = np.clip(np.linalg.norm(reach, axis=1), abs(thigh - shin) + 1e-3, thigh + shin - 1e-4)
        u = reach / np.linalg.norm(reach, axis=1, keepdims=True)
        bend = knee - hip
        pole = bend - (bend * u).sum(1, keepdims=True) * u
        pole /= np.linalg.norm(pole, axis=1, keepdims=True) + 1e-12
        cos_hip = np.clip((thigh ** 2 + dist ** 2 - shin ** 2) / (2 * thigh * dist), -1, 1)
        new_knee = hip + thigh * (cos_hip[:, None] * u + np.sqrt(1 - cos_hip ** 2)[:, None] * pole)
        r1 = _min_rotation(knee - hip, new_knee - hip)
        new_target = hip + u * dist[:, None]
        r2 = _min_rotation(np.einsum("mab,mb->ma", r1, ankle - knee), new_target - new_knee)
        g_hip, g_knee = r1 @ glob[sel, h], r2 @ r1 @ glob[sel, k]
        g_pelvis = glob[sel, PARENTS[h]]
        local[sel, h] = np.swapaxes(g_pelvis, 1, 2) @ g_hip
        local[sel, k] = np.swapaxes(g_hip, 1, 2) @ g_knee
        local[sel, a] = np.swapaxes(g_knee, 1, 2) @ glob[sel, a]


def _pin_offsets(world_soles: dict[str, np.ndarray], local_z: dict[str, np.ndarray], contact: np.ndarray,
                 rate: float) -> np.ndarray:
    """(N, 2, 2) horizontal ankle offsets that hold a standing foot where it is (the foot the root is locked to
    never moves; the other one would be dragged in double support by blends and turns), let go over 0.2 s."""
    n = contact.shape[0]
    out = np.zeros((n, 2, 2))
    release = np.exp(-np.arange(1, int(0.2 * rate) + 1) / (0.05 * rate))
    for i, s in enumerate(SIDES):
        v = local_z[s].argmin(axis=1)
        rows = np.arange(1, n)
        step = world_soles[s][rows, v[1:]] - world_soles[s][rows - 1, v[1:]]
        held = np.zeros(2)
        for f in range(1, n):
            if contact[f, i] and contact[f - 1, i]:
                held = held - step[f - 1]
                size = np.hypot(*held)
                if size > MAX_PIN:
                    held *= MAX_PIN / size  # past this the leg would not reach: the foot gives
            else:
                held = held * release[0]
            out[f, i] = held
    return out


def place_person(name: str, script: PersonScript, shape: ShapedBody, stand: LocalClip, gait: LocalClip,
                 jumps: list[LocalClip], t: np.ndarray, rate: float, floor_height) -> PersonMotion:
    local, height, contact = _compose(script, stand, gait, jumps, t)
    n = len(t)
    glob, pos = forward_kinematics(local, np.c_[np.zeros((n, 2)), height], shape.joints)
    soles = sole_points(shape, glob, pos)
    # a blend can lift a foot its source says is standing: a sole off the ground is not standing
    contact &= np.stack([soles[s][..., 2].min(axis=1) < CONTACT_HEIGHT for s in SIDES], axis=1)
    yaw, root_xy = _steer_and_lock(soles, contact, script, rate, script.gait_weight > 0.05)
    turn = rot_z(yaw)
    world_soles = {s: soles[s][..., :2] @ np.swapaxes(turn[:, :2, :2], 1, 2) + root_xy[:, None] for s in SIDES}
    pins = _pin_offsets(world_soles, {s: soles[s][..., 2] for s in SIDES}, contact, rate)
    world_soles = {s: world_soles[s] + pins[:, i, None] for i, s in enumerate(SIDES)}
    lift = _foot_grounds(world_soles, {s: soles[s][..., 2] for s in SIDES}, contact, floor_height, script.level_z)
    lower = lift.min(axis=1)
    body_lift = np.minimum(_moving_average(lower, int(0.25 * rate)), lower)
    local[:, 0] = turn @ local[:, 0]
    pelvis = np.c_[root_xy, height + body_lift]
    move = np.zeros((n, 2, 3))
    move[..., 2] = lift - body_lift[:, None]
    move[..., :2] = pins
    _leg_ik(local, pelvis, shape.joints, move)
    glob, pos = forward_kinematics(local, pelvis, shape.joints)
    soles = sole_points(shape, glob, pos)
    sole_height, sole_z = np.zeros((n, 2)), np.zeros((n, 2))
    for i, s in enumerate(SIDES):
        xy = soles[s]
        floor = floor_under(floor_height, xy[..., :2], script.level_z)
        sole_height[:, i] = (xy[..., 2] - floor).min(axis=1)
        sole_z[:, i] = xy[..., 2].min(axis=1)
    poses = Rotation.from_matrix(local.reshape(-1, 3, 3)).as_rotvec().reshape(n, 72)
    return PersonMotion(name, poses, pelvis - shape.joints[0], shape.betas, contact, sole_height, sole_z, pelvis,
                        yaw)


# ---------------------------------------------------------------------------------------------------------------
# the capture script

def _random_betas(rng: np.random.Generator) -> np.ndarray:
    betas = rng.normal(0.0, 0.3, 10)
    betas[:2] = rng.normal(0.0, 0.8, 2)  # stature and build vary most between people
    return np.clip(betas, -2.0, 2.0)


def script_capture(route_xyz: np.ndarray, floor_height, start_xy, start_yaw: float, duration_s: float, seed: int,
                   rate_hz: float = 100.0, body=None) -> TwoPersonMotion:
    """Both people's SMPL motion at rate_hz; route_xyz (K, 3) waypoints (the walk goes start -> route -> start).
    floor_height(x, y) -> z, vectorised; in a scene with several storeys give it a third argument,
    floor_height(x, y, near_z), near_z being the route's floor height where the person is: it picks the storey."""
    from hisc4d.body.layer import BodyModel  # torch is only needed here, when no body model is passed
    body = body or BodyModel.load()
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    start_xy = np.asarray(start_xy, float)
    facing = np.array([np.cos(start_yaw), np.sin(start_yaw)])
    # the last leg comes back along the marker direction, so the wearer ends facing it for the end jump
    route_xyz = np.asarray(route_xyz, float)
    points = np.vstack([start_xy, route_xyz[:, :2], start_xy - 2.0 * facing, start_xy])
    path = Path2D(points, np.r_[route_xyz[0, 2], route_xyz[:, 2], route_xyz[-1, 2], route_xyz[-1, 2]])

    a_pose_s = rng.uniform(2.2, 3.0)
    start_jump_at = a_pose_s
    jump_len = 2 * JUMP_HALF_WINDOW_S
    walk_from = start_jump_at + jump_len + 0.3
    end_jump_at = duration_s - jump_len - 0.5
    walk_until = end_jump_at - 0.5
    ramp = 1.0
    walk_time = walk_until - walk_from
    if walk_time < 6.0:
        raise ValueError(f"a {duration_s:.1f} s capture leaves {walk_time:.1f} s to walk; give at least "
                         f"{duration_s + 6.0 - walk_time:.1f} s")
    cruise = path.length / (walk_time - ramp)
    if cruise > 1.5:
        raise ValueError(f"the route ({path.length:.1f} m with the way back) needs {cruise:.2f} m/s in "
                         f"{walk_time:.1f} s of walking; 1.5 m/s is the most: lengthen duration_s")
    cruise = max(cruise, 0.6)
    walk_end = walk_from + ramp + path.length / cruise  # slow walkers stand at the start until the end jump
    speed = cruise * _ramp(t, walk_from, walk_end, ramp)
    progress = np.cumsum(speed) / rate_hz
    progress *= path.length / max(progress[-1], 1e-9)

    shapes = [ShapedBody.of(body, _random_betas(rng)) for _ in range(2)]
    gaits = [gait_cycle(body, s) for s in shapes]
    jumps = [jump_clip(shapes[0], apex)[0] for apex in JUMP_APEXES_S]
    stands = [a_pose(n, s) for s in shapes]
    walk_span = walk_end - walk_from

    def at_fraction(x: float) -> float:
        return walk_from + x * walk_span

    # wearer
    jump_weight = np.zeros(n)
    jump_frame = np.zeros(n)
    jump_index = np.full(n, -1)
    for k, at in enumerate((start_jump_at, end_jump_at)):
        on = (t >= at) & (t <= at + jump_len)
        jump_index[on] = k
        jump_weight[on] = _ramp(t[on], at, at + jump_len, 0.4)
        jump_frame[on] = (t[on] - at) * jumps[k].rate
    wearer_wave = (at_fraction(0.22), at_fraction(0.22) + 2.0)
    wearer_script = PersonScript(
        gait_weight=_smoothstep(speed / 0.5), gait_phase=gait_phase(speed, rate_hz, gaits[0]),
        jump_weight=jump_weight, jump_frame=jump_frame, jump_clip_index=jump_index,
        wave_weight=_ramp(t, *wearer_wave, 0.4), target_xy=path.at(progress), level_z=path.height(progress),
        start_xy=start_xy,
        start_yaw=start_yaw)

    # second person: 5 m ahead, closing to ~3 m, side by side in the middle, beside the wearer at the end
    side = (at_fraction(0.45), at_fraction(0.7))
    lead = np.interp(t, [walk_from, at_fraction(0.2), side[0] - 0.1 * walk_span, side[0], side[1],
                         side[1] + 0.1 * walk_span, at_fraction(0.85), walk_end],
                     [5.0, 3.0, 3.0, 0.0, 0.0, 3.0, 3.0, 0.0])
    lateral = np.interp(t, [side[0] - 0.1 * walk_span, side[0], side[1], side[1] + 0.1 * walk_span,
                            at_fraction(0.85), walk_end], [0.0, 1.0, 1.0, 0.0, 0.0, 1.5])
    lead = np.where(t < walk_from, 5.0, lead)
    s2 = np.clip(progress + lead, 0.0, path.length)
    target2 = path.at(s2) + lateral[:, None] * path.normal(s2)
    # 5 m ahead along the way the walk will go: straight ahead is the marker's wall
    second_start = path.at(np.array([min(5.0, path.length)]))[0]
    blend_in = _smoothstep((t - walk_from) / 3.0)[:, None]  # from where it stands onto the route
    target2 = (1 - blend_in) * second_start + blend_in * target2
    speed2 = _moving_average(np.linalg.norm(np.gradient(target2, axis=0), axis=1) * rate_hz, int(rate_hz))
    speed2 = np.where((t > walk_from) & (t < walk_end + 1.0), speed2, 0.0)
    second_wave = (at_fraction(0.18), at_fraction(0.18) + 2.5)
    second_script = PersonScript(
        gait_weight=_smoothstep(speed2 / 0.5), gait_phase=gait_phase(speed2, rate_hz, gaits[1]),
        jump_weight=np.zeros(n), jump_frame=np.zeros(n), jump_clip_index=np.full(n, -1),
        wave_weight=_ramp(t, *second_wave, 0.4), target_xy=target2, level_z=path.height(s2), start_xy=second_start,
        start_yaw=start_yaw)

    wearer = place_person("wearer", wearer_script, shapes[0], stands[0], gaits[0], jumps, t, rate_hz,
                          floor_height)
    second = place_person("second", second_script, shapes[1], stands[1], gaits[1], [], t, rate_hz, floor_height)

    def apex(at: float) -> float:
        on = (t >= at) & (t <= at + jump_len)
        return float(t[on][np.argmax(wearer.pelvis[on, 2])])

    events = {"a_pose": (0.0, a_pose_s), "start_jump": (start_jump_at, start_jump_at + jump_len),
              "walk": (walk_from, walk_end), "second_waves": second_wave, "wearer_waves": wearer_wave,
              "side_by_side": side, "end_jump": (end_jump_at, end_jump_at + jump_len)}
    return TwoPersonMotion(wearer, second, rate_hz, t, apex(start_jump_at), apex(end_jump_at), events)


# ---------------------------------------------------------------------------------------------------------------
# what the inertial suit (PN Studio) reports

@dataclass(frozen=True)
class MocapClock:
    """The suit's clock against the LiDAR's: lidar_time = offset_s + mocap_time * rate (rate = 1 - ppm 1e-6)."""
    offset_s: float
    rate: float

    @property
    def ppm(self) -> float:
        return (1.0 / self.rate - 1.0) * 1e6

    def to_lidar(self, mocap_time_s):
        return self.offset_s + np.asarray(mocap_time_s) * self.rate

    def to_mocap(self, lidar_time_s):
        return (np.asarray(lidar_time_s) - self.offset_s) / self.rate


@dataclass
class SuitReport:
    """PN Studio's view of one person: frame k was sampled at mocap time k / rate_hz (lidar time `lidar_time_s`)
    and reached the host at `receive_time_s` (lidar clock); dropped frames have valid False (their values are
    still filled, for shape only)."""
    poses: np.ndarray           # (M, 72) world-convention SMPL pose with the suit's errors
    trans: np.ndarray           # (M, 3)
    betas: np.ndarray
    frame_index: np.ndarray     # (M,) the suit's frame counter
    mocap_time_s: np.ndarray    # (M,)
    lidar_time_s: np.ndarray    # (M,) true time of the pose
    receive_time_s: np.ndarray  # (M,) host receive time, lidar clock, with jitter
    valid: np.ndarray           # (M,) False for dropped frames
    clock: MocapClock
    heading_drift: np.ndarray   # (M,) rad, the suit's yaw error
    position_error: np.ndarray  # (M, 3) m, suit minus truth of the pelvis (horizontal drift, height error)
    distance_travelled: np.ndarray  # (M,) m, horizontal pelvis path length so far


def _resample(person: PersonMotion, rate_hz: float, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose quaternions (M, 24, 4), pelvis (M, 3) and the nearest frame (M,) at arbitrary times (s)."""
    n = person.poses.shape[0]
    f = np.clip(times * rate_hz, 0, n - 1 - 1e-9)
    i0 = np.floor(f).astype(int)
    w = f - i0
    i1 = np.minimum(i0 + 1, n - 1)
    q = Rotation.from_rotvec(person.poses.reshape(-1, 3)).as_quat().reshape(n, 24, 4)
    quat = _nlerp(q[i0], q[i1], w[:, None])
    pelvis = (1 - w)[:, None] * person.pelvis[i0] + w[:, None] * person.pelvis[i1]
    return quat, pelvis, np.where(w < 0.5, i0, i1)


def inertial_suit_errors(person: PersonMotion, rate_hz: float, seed: int, *, drift_per_metre: float = 0.08,
                         scale_error_sd: float = 0.015, heading_drift_deg_per_sqrt_s: float = 0.25,
                         pose_noise_deg: float = 2.0, drop_probability: float = 0.003,
                         burst_every_s: float = 30.0, ppm_range: tuple[float, float] = (50.0, 200.0),
                         offset_range_s: tuple[float, float] = (0.5, 5.0), latency_s: float = 0.004,
                         jitter_s: float = 0.0015) -> SuitReport:
    """The person as PN Studio would stream them: translation that drifts with distance (a random walk of
    drift_per_metre per sqrt(m) plus a stride-scale error), a slowly wandering heading, the hips kept at their
    height above the lowest foot on a virtual flat floor (the suit knows nothing of stairs or slopes), a few
    degrees of smooth local pose noise, dropped frames, and its own clock (offset, 50-200 ppm rate error).
    The suit's world starts where the person truly is; poses keep the world convention (Z up, R_WORLD_SMPL
    folded in), pn_studio_frames turns them into PN's Y-up channels."""
    rng = np.random.default_rng(seed)
    ppm = rng.uniform(*ppm_range) * rng.choice([-1.0, 1.0])
    clock = MocapClock(float(rng.uniform(*offset_range_s)), 1.0 / (1.0 + ppm * 1e-6))
    duration = (person.poses.shape[0] - 1) / rate_hz
    first = int(np.ceil(clock.to_mocap(0.0) * rate_hz))
    last = int(np.floor(clock.to_mocap(duration) * rate_hz))
    frame_index = np.arange(first, last + 1)
    mocap_time = frame_index / rate_hz
    lidar_time = clock.to_lidar(mocap_time)
    m = len(frame_index)
    quat, pelvis, nearest = _resample(person, rate_hz, lidar_time)

    step = np.diff(pelvis[:, :2], axis=0, prepend=pelvis[:1, :2])
    dist = np.linalg.norm(step, axis=1)
    travelled = np.cumsum(dist)
    dt = 1.0 / rate_hz
    heading = np.cumsum(rng.normal(0.0, np.radians(heading_drift_deg_per_sqrt_s) * np.sqrt(dt), m))
    scale = 1.0 + rng.normal(0.0, scale_error_sd)
    c, s = np.cos(heading), np.sin(heading)
    rotated = np.stack([c * step[:, 0] - s * step[:, 1], s * step[:, 0] + c * step[:, 1]], axis=1) * scale
    walk = rng.normal(0.0, 1.0, (m, 2)) * (drift_per_metre * np.sqrt(dist))[:, None]
    suit_xy = pelvis[0, :2] + np.cumsum(rotated + walk, axis=0)

    # height from the legs: the hips above the lowest standing sole, that ground held while in the air
    standing = person.contact[nearest]
    sole_z = np.where(standing, person.sole_z[nearest], np.inf).min(axis=1)
    ground = _hold_last(np.where(np.isfinite(sole_z), sole_z, np.nan))
    suit_z = pelvis[:, 2] - ground

    mats = _mats(quat)
    mats[:, 0] = rot_z(heading) @ mats[:, 0]
    noise = np.zeros((m, 23, 3))
    keep = np.exp(-dt / 0.5)  # a noise that wanders over about half a second, as sensor misalignment does
    sd = np.radians(pose_noise_deg) / np.sqrt(3)
    state = rng.normal(0.0, sd, (23, 3))
    for f in range(m):
        state = keep * state + np.sqrt(1 - keep ** 2) * rng.normal(0.0, sd, (23, 3))
        noise[f] = state
    mats[:, 1:] = Rotation.from_rotvec(noise.reshape(-1, 3)).as_matrix().reshape(m, 23, 3, 3) @ mats[:, 1:]
    poses = Rotation.from_matrix(mats.reshape(-1, 3, 3)).as_rotvec().reshape(m, 72)
    suit_pelvis = np.c_[suit_xy, suit_z]
    joints0 = person.pelvis[0] - person.trans[0]

    valid = rng.random(m) >= drop_probability
    for _ in range(rng.poisson(max(duration / burst_every_s, 0.0))):
        a = rng.integers(0, m)
        valid[a:a + rng.integers(5, 25)] = False  # a radio burst loses a run of frames
    receive = lidar_time + latency_s + rng.gamma(2.0, jitter_s / 2.0, m)
    error = suit_pelvis - pelvis
    return SuitReport(poses, suit_pelvis - joints0, person.betas, frame_index, mocap_time, lidar_time, receive,
                      valid, clock, heading, error, travelled)


def _hold_last(x: np.ndarray) -> np.ndarray:
    idx = np.where(np.isnan(x), 0, np.arange(len(x)))
    np.maximum.accumulate(idx, out=idx)
    out = x[idx]
    if np.isnan(out[0]):
        first = np.flatnonzero(~np.isnan(x))
        out[np.isnan(out)] = x[first[0]] if first.size else 0.0
    return out


# ---------------------------------------------------------------------------------------------------------------
# PN Studio's skeleton and the channel values of its broadcast frames

PN_CHANNELS = ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")
# Right-hand finger bones (cm, parent, offset, End Site) of a real Axis Neuron skeleton; the left hand mirrors X.
PN_RIGHT_FINGERS = (
    ("RightHandThumb1", "RightHand", (-2.85, 0.218, 3.573), None),
    ("RightHandThumb2", "RightHandThumb1", (-4.217, 0.0, 0.0), None),
    ("RightHandThumb3", "RightHandThumb2", (-2.93, 0.0, 0.0), (-2.512, 0.0, 0.0)),
    ("RightInHandIndex", "RightHand", (-3.692, 0.582, 2.266), None),
    ("RightHandIndex1", "RightInHandIndex", (-5.974, -0.105, 1.144), None),
    ("RightHandIndex2", "RightHandIndex1", (-4.145, 0.0, 0.0), None),
    ("RightHandIndex3", "RightHandIndex2", (-2.35, 0.0, 0.0), (-2.067, 0.0, 0.0)),
    ("RightInHandMiddle", "RightHand", (-3.873, 0.592, 0.867), None),
    ("RightHandMiddle1", "RightInHandMiddle", (-5.925, -0.096, 0.359), None),
    ("RightHandMiddle2", "RightHandMiddle1", (-4.523, 0.0, 0.0), None),
    ("RightHandMiddle3", "RightHandMiddle2", (-2.835, 0.0, 0.0), (-2.261, 0.0, 0.0)),
    ("RightInHandRing", "RightHand", (-3.854, 0.616, -0.148), None),
    ("RightHandRing1", "RightInHandRing", (-5.307, -0.025, -0.548), None),
    ("RightHandRing2", "RightHandRing1", (-3.942, 0.0, 0.0), None),
    ("RightHandRing3", "RightHandRing2", (-2.735, 0.0, 0.0), (-2.126, 0.0, 0.0)),
    ("RightInHandPinky", "RightHand", (-3.62, 0.537, -1.376), None),
    ("RightHandPinky1", "RightInHandPinky", (-4.742, -0.025, -1.249), None),
    ("RightHandPinky2", "RightHandPinky1", (-3.157, 0.0, 0.0), None),
    ("RightHandPinky3", "RightHandPinky2", (-1.995, 0.0, 0.0), (-1.884, 0.0, 0.0)),
)


def pn_studio_template(rest_joints: np.ndarray) -> Bvh:
    """PN Studio's 59-joint skeleton (cm, Y up, facing +Z, 6 YXZ channels per joint) on the body's rest joints
    (SMPL axes, metres); fingers are the fixed bones of a real Axis skeleton."""
    p = {name: rest_joints[i] * 100.0 for i, name in enumerate(JOINT_NAMES)}
    p["neck1"] = (p["neck"] + p["head"]) / 2  # PN splits the neck in two, SMPL has one bone
    bones = [("Hips", None, "pelvis", None)]
    for side, pre in (("right", "Right"), ("left", "Left")):
        bones += [(f"{pre}UpLeg", "Hips", f"{side}_hip", None), (f"{pre}Leg", f"{pre}UpLeg", f"{side}_knee", None),
                  (f"{pre}Foot", f"{pre}Leg", f"{side}_ankle", p[f"{side}_foot"] - p[f"{side}_ankle"])]
    bones += [("Spine", "Hips", "spine1", None), ("Spine1", "Spine", "spine2", None),
              ("Spine2", "Spine1", "spine3", None), ("Neck", "Spine2", "neck", None),
              ("Neck1", "Neck", "neck1", None), ("Head", "Neck1", "head", np.array([0.0, 12.0, 0.0]))]
    smpl_point = {}
    for side, pre in (("right", "Right"), ("left", "Left")):
        for suffix, joint, parent in (("Shoulder", "collar", "Spine2"), ("Arm", "shoulder", f"{pre}Shoulder"),
                                      ("ForeArm", "elbow", f"{pre}Arm"), ("Hand", "wrist", f"{pre}ForeArm")):
            bones.append((f"{pre}{suffix}", parent, f"{side}_{joint}", None))
        mirror = np.array([1.0, 1.0, 1.0]) if side == "right" else np.array([-1.0, 1.0, 1.0])
        for name, parent, offset, end in PN_RIGHT_FINGERS:
            smpl_point[name.replace("Right", pre)] = (parent.replace("Right", pre), np.array(offset) * mirror,
                                                      None if end is None else np.array(end) * mirror)
    names, joints, position = [], [], {}
    for name, parent, point, end in bones:
        offset = p[point] if parent is None else p[point] - position[parent]
        position[name] = p[point]
        joints.append(Joint(name, -1 if parent is None else names.index(parent), np.asarray(offset, float),
                            PN_CHANNELS, None if end is None else np.asarray(end, float)))
        names.append(name)
        if name.endswith("Hand"):
            for finger, (parent_name, offset, end) in smpl_point.items():
                if not finger.startswith(name.replace("Hand", "")):
                    continue
                position[finger] = position[parent_name] + offset
                joints.append(Joint(finger, names.index(parent_name), offset, PN_CHANNELS, end))
                names.append(finger)
    return Bvh(joints, 0.01, np.zeros((0, 6 * len(joints))), "<pn_studio>")


def pn_studio_frames(poses: np.ndarray, trans: np.ndarray, betas: np.ndarray, body,
                     rate_hz: float = 100.0) -> Bvh:
    """The motion as PN Studio streams it (59 joints x 6 channels a frame: the values `encode_binary` carries with
    displacement), from world-convention SMPL poses (Z up): PN's world is SMPL's Y-up frame."""
    shape = ShapedBody.of(body, np.asarray(betas, float))
    n = poses.shape[0]
    mats = Rotation.from_rotvec(poses[:, :3]).as_matrix()
    smpl_poses = poses.copy()
    smpl_poses[:, :3] = Rotation.from_matrix(R_WORLD_SMPL.T @ mats).as_rotvec()
    smpl_trans = (trans + shape.joints[0]) @ R_WORLD_SMPL - shape.joints[0]
    template = pn_studio_template(shape.joints)
    template.frame_time = 1.0 / rate_hz
    out = smpl_to_bvh(smpl_poses, smpl_trans, template, shape.joints, detect_skeleton(template))
    assert out.motion.shape == (n, 6 * 59)
    return out
