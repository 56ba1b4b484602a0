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
from scipy.ndimage import binary_closing, binary_opening, maximum_filter1d, minimum_filter1d
from scipy.spatial import ConvexHull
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
SWING_CLEARANCE = 0.025    # m: the least toe clearance of a swinging foot over the floor
MAX_PIN = 0.65             # m a standing foot is held against what the blended pose wants
JUMP_CONTACT_HEIGHT = 0.025  # m: in a jump a sole this low stands, however fast the mocap foot shuffles
JUMP_FLICKER_S = 0.08      # shorter flights or stances of a jump clip are mocap noise
JUMP_CLEARANCE = 0.025     # m: a foot off the ground in a jump is this far up from its first frame (take-off)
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
    sole_rest: dict[str, np.ndarray]      # side -> (S, 3) rest vertices of the heel and toe sets that can be lowest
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
            idx = _outer_sole_vertices(np.concatenate([body.regions.heel[side], body.regions.toe[side]]),
                                       v_shaped, model.weights)
            w = model.weights[idx]
            used = np.flatnonzero(w.max(axis=0) > 1e-4)
            rest[side], sel[side] = v_shaped[idx], used
            weights[side] = w[:, used] / w[:, used].sum(axis=1, keepdims=True)
        return cls(np.asarray(betas, float), joints, rest, weights, sel)


def _outer_sole_vertices(idx: np.ndarray, vertices: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The vertices of idx on the convex hull of their part (ankle or toes: the joint that moves them most): the
    lowest point of a rigid part over any floor plane is one of them, at a quarter of the count."""
    part = weights[idx].argmax(axis=1)
    keep = []
    for j in np.unique(part):
        members = idx[part == j]
        keep.append(members[ConvexHull(vertices[members]).vertices] if len(members) > 4 else members)
    return np.sort(np.concatenate(keep))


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
    sway: np.ndarray | None = None  # (F, 2) pelvis xy off a steady walk along +X (gait cycles): the sway and
    # surge that keep the clip's standing foot still


def gait_phase(speed: np.ndarray, rate: float, gait: "LocalClip") -> np.ndarray:
    """Gait phase for a speed profile: it starts and ends in the middle of a left swing, so that walking starts
    and stops with the right foot standing and the left one stepping (the stride is stretched by < 1/cycles)."""
    travel = np.cumsum(speed) / rate
    per_swing = 1.0 / gait.cycles
    total = travel[-1] / gait.stride
    swings = max(1.0, np.round(total / per_swing)) * per_swing
    return gait.left_swing_phase + travel / gait.stride * (swings / max(total, 1e-9))


def _clip_to_local(poses: np.ndarray, trans: np.ndarray, rate: float, shape: ShapedBody,
                   heading: float, jump: bool = False) -> LocalClip:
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
        if jump:  # height alone, without the flicker of a noisy mocap foot: a jump leaves the floor or not
            flicker = np.ones(max(1, int(JUMP_FLICKER_S * rate)), bool)
            low = lowest[:, i] - ground < JUMP_CONTACT_HEIGHT
            contact[:, i] = binary_opening(binary_closing(low, flicker, border_value=1), flicker, border_value=1)
        else:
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
    stride = float(np.linalg.norm(travel[:2]))
    moved = ((motion.trans[a:b + 1] - motion.trans[a]) @ R_WORLD_SMPL.T)[:, :2] @ rot_z(heading)[:2, :2]
    sway = moved - u[:, None] * np.array([stride, 0.0])
    sway = sway[drop] - sway[drop].mean(axis=0)
    return LocalClip(clip.root[drop], clip.body[drop], clip.height[drop], clip.contact[drop], clip.rate,
                     stride, cycles, swing_phase, sway)


def jump_clip(shape: ShapedBody, apex_s: float) -> tuple[LocalClip, float]:
    """A two-footed jump of the CMU clip around `apex_s`, and the apex's time from the window start."""
    motion = bvh_to_smpl(read_bvh(shared_data_dir() / "mocap" / JUMP_CLIP), shape.joints)
    rate = motion.frame_rate
    near = slice(int((apex_s - 0.4) * rate), int((apex_s + 0.4) * rate))
    apex = near.start + int(np.argmax(motion.trans[near, 1]))
    half = int(JUMP_HALF_WINDOW_S * rate)
    window = slice(apex - half, apex + half + 1)
    heading = float(np.mean(_facing(motion.poses[window])))
    clip = _clip_to_local(motion.poses[window], motion.trans[window], rate, shape, heading, jump=True)
    return clip, half / rate


def _sample(clip: LocalClip, frame: np.ndarray, cyclic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Root, body, height and contact at fractional clip frames."""
    root, body, height, contact, _ = _sample_all(clip, frame, cyclic)
    return root, body, height, contact


def _sample_all(clip: LocalClip, frame: np.ndarray, cyclic: bool):
    """Root, body, height, contact and sway (zero if the clip has none) at fractional clip frames."""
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
    sway = np.zeros((len(frame), 2)) if clip.sway is None else \
        (1 - w)[:, None] * clip.sway[i0] + w[:, None] * clip.sway[i1]
    return root, body, height, contact, sway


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
# the path: the route with rounded corners, walked by arc length, sharp corners turned in place

CORNER_CUT_M = 0.2          # a rounded corner passes at most this far inside the route's corner
MAX_CORNER_RADIUS_M = 2.5
MIN_CORNER_RADIUS_M = 0.25  # a corner that cannot be rounded wider than this is turned in place
PIVOT_TURN_DEG = 120.0      # corners sharper than this are turned in place
PATH_SAMPLE_M = 0.02
LATERAL_ACCEL = 0.8         # m/s^2 on a curve
WALK_ACCEL = 1.0            # m/s^2 starting and stopping
MAX_WALK_TURN_RATE = np.radians(90.0)
TURN_STEP_S = 0.45          # one step of a turn in place
TURN_STEP_DEG = 75.0        # the most one foot turns in a step of a turn in place
TURN_STEP_LIFT_M = 0.05     # how high a turning step lifts the foot
STAIRS_SPEED = 0.6          # m/s over the ground on stairs and steep slopes
SIDE_GAP_M = 0.8            # pelvis to pelvis, walking side by side or one behind the other
SIDE_RAMP = 0.15            # of the walk, moving over to the wearer's side and back
BODY_CLEARANCE_M = 0.45     # pelvis axis to the nearest obstacle at the side
U_TURN_DEG = 150.0          # a pivot this sharp turns back: walking beside, the second person changes sides
KEEP_APART_M = 0.7          # root to root: the second person steps aside to this (pelvis sway is ~5 cm) ...
STEP_ASIDE_AT_M = 0.6       # ... when the pair would come closer than this (nobody shuffles a few cm aside)
STEP_ASIDE_S = 0.8          # how long stepping aside and back takes


def _wrap(a):
    return (np.asarray(a, float) + np.pi) % (2 * np.pi) - np.pi


@dataclass
class SmoothPath:
    """Dense samples of a route with rounded corners: where, which way along it, how curved, and the route's
    floor height there; pivots are the corners turned in place (sample index, turn angle)."""
    xy: np.ndarray         # (M, 2)
    s: np.ndarray          # (M,) arc length
    yaw: np.ndarray        # (M,) tangent direction, continuous (pivots included)
    curvature: np.ndarray  # (M,) 1/m
    u: np.ndarray          # (M,) arc length along the original polyline (to couple two walkers)
    level_z: np.ndarray    # (M,)
    pivots: list[tuple[int, float]]

    @property
    def length(self) -> float:
        return float(self.s[-1])


def smooth_path(points_xy: np.ndarray, z: np.ndarray | None = None, u0: float = 0.0) -> SmoothPath:
    """The polyline with each corner rounded by the widest arc that cuts it by at most CORNER_CUT_M and fits its
    legs; corners sharper than PIVOT_TURN_DEG (or too tight to round) become pivots."""
    points_xy = np.asarray(points_xy, float)
    keep = np.r_[True, np.linalg.norm(np.diff(points_xy, axis=0), axis=1) > 1e-6]
    pts = points_xy[keep]
    zs = np.zeros(len(pts)) if z is None else np.asarray(z, float)[keep]
    if len(pts) < 2:
        raise ValueError("a path needs two distinct points")
    seg = np.diff(pts, axis=0)
    length = np.linalg.norm(seg, axis=1)
    direction = seg / length[:, None]
    heading = np.arctan2(direction[:, 1], direction[:, 0])
    u_vertex = u0 + np.r_[0.0, np.cumsum(length)]
    turn = _wrap(np.diff(heading))
    # corner k (1..K-2): the tangent distance d_k its arc takes from each leg, and its radius
    d = np.zeros(len(pts))
    radius = np.zeros(len(pts))
    pivot = np.zeros(len(pts), bool)
    for k in range(1, len(pts) - 1):
        th = abs(turn[k - 1])
        if th < 1e-4:
            continue
        half = th / 2
        r = min(MAX_CORNER_RADIUS_M, CORNER_CUT_M / (1 / np.cos(half) - 1) if th < np.pi - 1e-6 else 0.0,
                0.5 * min(length[k - 1], length[k]) / np.tan(half) if th < np.pi - 1e-6 else 0.0)
        if th > np.radians(PIVOT_TURN_DEG) or r < MIN_CORNER_RADIUS_M:
            pivot[k] = True
        else:
            radius[k], d[k] = r, r * np.tan(half)
    xy, yaw, curv, u, pivots = [], [], [], [], []
    yaw_now = heading[0]

    def line(a, b, ua, ub, h):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / PATH_SAMPLE_M)))
        f = np.arange(n) / n
        xy.append(a + f[:, None] * (b - a))
        u.append(ua + f * (ub - ua))
        yaw.append(np.full(n, h))
        curv.append(np.zeros(n))

    for k in range(len(pts) - 1):
        a = pts[k] + d[k] * direction[k]
        b = pts[k + 1] - d[k + 1] * direction[k]
        line(a, b, u_vertex[k] + d[k], u_vertex[k + 1] - d[k + 1], yaw_now)
        if k + 1 == len(pts) - 1:
            break
        th = turn[k]
        if pivot[k + 1]:
            pivots.append((sum(len(x) for x in xy), float(th)))
        elif d[k + 1] > 0:
            r = radius[k + 1]
            centre = b + np.sign(th) * r * np.array([-direction[k, 1], direction[k, 0]])
            n = max(2, int(np.ceil(r * abs(th) / PATH_SAMPLE_M)))
            f = np.arange(n) / n
            ang = yaw_now + f * th
            normal_out = np.sign(th) * np.stack([np.sin(ang), -np.cos(ang)], axis=1)
            xy.append(centre + r * normal_out)
            u.append(u_vertex[k + 1] - d[k + 1] + f * 2 * d[k + 1])
            yaw.append(ang)
            curv.append(np.full(n, 1.0 / r))
        yaw_now = yaw_now + th
    xy.append(pts[-1:])
    u.append(u_vertex[-1:])
    yaw.append(np.array([yaw_now]))
    curv.append(np.zeros(1))
    xy, yaw, curv, u = (np.concatenate(x) for x in (xy, yaw, curv, u))
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))]
    level = np.interp(u, u_vertex, zs)
    return SmoothPath(xy, s, yaw, curv, u, level, pivots)


def cut_polyline(points: np.ndarray, start_m: float, end_m: float) -> np.ndarray:
    """The piece of a polyline (K, D) between two arc lengths (measured in xy)."""
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1))]
    inner = points[(s > start_m) & (s < end_m)]
    at = [np.array([np.interp(x, s, points[:, i]) for i in range(points.shape[1])]) for x in (start_m, end_m)]
    return np.vstack([at[0], inner, at[1]])


def _pivot_frames(turn: float, rate: float) -> int:
    steps = max(2, 2 * int(np.ceil(abs(turn) / np.radians(TURN_STEP_DEG))))
    return int(round(steps * TURN_STEP_S * rate))


@dataclass
class WalkPlan:
    """A path walked at a cruise speed, frame by frame at `rate`: turning in place where `pivoting`."""
    xy: np.ndarray
    yaw: np.ndarray
    s: np.ndarray
    u: np.ndarray
    level_z: np.ndarray
    pivoting: np.ndarray
    rate: float

    @property
    def duration_s(self) -> float:
        return len(self.s) / self.rate


def plan_walk(path: SmoothPath, start_yaw: float, end_yaw: float | None, cruise: float, rate: float) -> WalkPlan:
    """Turn in place from start_yaw onto the path, walk it (speed limited by the curvature and by starting and
    stopping at each pivot), turn in place at the pivots and at the end onto end_yaw."""
    stops = [0] + [i for i, _ in path.pivots] + [len(path.s) - 1]
    turns = [float(_wrap(path.yaw[0] - start_yaw))] + [t for _, t in path.pivots]
    turns.append(0.0 if end_yaw is None else float(_wrap(end_yaw - path.yaw[-1])))
    limit = np.minimum(cruise, np.sqrt(LATERAL_ACCEL / np.maximum(path.curvature, 1e-9)))
    limit = np.minimum(limit, MAX_WALK_TURN_RATE / np.maximum(path.curvature, 1e-9))
    grade = np.abs(np.gradient(path.level_z)) / np.maximum(np.gradient(path.s), 1e-9)
    limit = np.where(maximum_filter1d(grade, int(1.0 / PATH_SAMPLE_M)) > 0.15, np.minimum(limit, STAIRS_SPEED),
                     limit)
    pieces = {k: [] for k in ("s", "yaw", "pivoting")}
    yaw_offset = float(start_yaw - path.yaw[0] + turns[0])  # the path's yaw is continuous; so is the walker's

    def pivot(yaw_from, turn, at_s):
        if abs(turn) < np.radians(3.0):
            return
        m = _pivot_frames(turn, rate)
        pieces["s"].append(np.full(m, at_s))
        pieces["yaw"].append(yaw_from + turn * _smoothstep((np.arange(m) + 1) / m))
        pieces["pivoting"].append(np.ones(m, bool))

    pivot(float(start_yaw), turns[0], 0.0)
    for b, (i0, i1) in enumerate(zip(stops[:-1], stops[1:])):
        ds = np.diff(path.s[i0:i1 + 1])
        v = limit[i0:i1 + 1].copy()
        v[0] = v[-1] = 0.0
        for j in range(1, len(v)):
            v[j] = min(v[j], np.sqrt(v[j - 1] ** 2 + 2 * WALK_ACCEL * ds[j - 1]))
        for j in range(len(v) - 2, -1, -1):
            v[j] = min(v[j], np.sqrt(v[j + 1] ** 2 + 2 * WALK_ACCEL * ds[j]))
        t_at = np.r_[0.0, np.cumsum(ds / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-3))]
        m = max(1, int(np.ceil(t_at[-1] * rate)))
        s = np.interp(np.arange(1, m + 1) / rate, t_at, path.s[i0:i1 + 1])
        pieces["s"].append(s)
        # the yaw before the stop: a pivot's own sample already has the yaw after the turn
        pieces["yaw"].append(np.interp(s, path.s[i0:i1], path.yaw[i0:i1]) + yaw_offset)
        pieces["pivoting"].append(np.zeros(m, bool))
        pivot(float(path.yaw[i1 - 1] + yaw_offset), turns[b + 1], float(path.s[i1]))
    s, yaw, pivoting = (np.concatenate(pieces[k]) for k in ("s", "yaw", "pivoting"))
    xy = np.stack([np.interp(s, path.s, path.xy[:, i]) for i in range(2)], axis=1)
    return WalkPlan(xy, yaw, s, np.interp(s, path.s, path.u), np.interp(s, path.s, path.level_z), pivoting, rate)


def _cruise_for(path: SmoothPath, start_yaw: float, end_yaw: float, available_s: float, rate: float) -> float:
    """The cruise speed (0.6-1.5 m/s) that walks the path in the time available (the slowest if it is short)."""
    lo, hi = 0.6, 1.5
    if plan_walk(path, start_yaw, end_yaw, hi, rate).duration_s > available_s:
        raise ValueError(f"the route ({path.length:.1f} m) does not fit {available_s:.1f} s of walking at "
                         f"{hi} m/s: lengthen duration_s")
    if plan_walk(path, start_yaw, end_yaw, lo, rate).duration_s <= available_s:
        return lo
    for _ in range(25):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if plan_walk(path, start_yaw, end_yaw, mid, rate).duration_s > available_s else (lo, mid)
    return hi


def _turn_steps(pivoting: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 2) feet on the ground while turning in place: alternating steps, the foot on the inside first."""
    on = np.ones((len(yaw), 2), bool)
    edges = np.flatnonzero(np.diff(np.r_[0, pivoting.astype(int), 0]))
    for a, b in zip(edges[0::2], edges[1::2]):
        turn = yaw[b - 1] - yaw[a]
        steps = max(2, 2 * int(np.ceil(abs(turn) / np.radians(TURN_STEP_DEG))))
        span = (b - a) / steps
        first = 0 if turn > 0 else 1  # turning left, the left foot leads
        for j in range(steps):
            lo, hi = int(a + (j + 0.15) * span), int(a + (j + 0.85) * span)
            on[lo:hi, (first + j) % 2] = False
    return on


# ---------------------------------------------------------------------------------------------------------------
# one person: local pose stream -> placed on the floor

@dataclass
class PersonScript:
    """Per frame: weights of the sources, the gait phase, where the pelvis is and which way it faces."""
    gait_weight: np.ndarray
    gait_phase: np.ndarray       # cycles (fractional)
    jump_weight: np.ndarray
    jump_frame: np.ndarray       # fractional jump-clip frames
    jump_clip_index: np.ndarray  # which jump clip (0 start, 1 end), -1 none
    wave_weight: np.ndarray
    root_xy: np.ndarray          # (N, 2) pelvis over the floor
    yaw: np.ndarray              # (N,) facing
    level_z: np.ndarray          # (N,) the route's floor height there, for floor queries on several storeys
    feet_down: np.ndarray        # (N, 2) False while a foot steps during a turn in place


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
    root, body, height = stand.root.copy(), stand.body.copy(), stand.height.copy()
    contact = stand.contact.copy()
    g_root, g_body, g_height, g_contact, g_sway = _sample_all(gait, script.gait_phase * gait.root.shape[0], True)
    w = script.gait_weight
    sway = w[:, None] * g_sway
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
    return local, height, contact & script.feet_down, sway


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[0::2], edges[1::2]))


def _bridge_swings(values: np.ndarray, contact: np.ndarray) -> None:
    """Fill the frames off the ground (in place) with a smooth blend from the value the foot left with to the one
    it lands with (held at either end of the sequence)."""
    n = len(contact)
    for a, b in _runs(~contact):
        if a == 0 and b == n:
            return
        before = values[a - 1] if a > 0 else (values[b] if b < n else 0.0 * values[0])
        after = values[b] if b < n else before
        w = _smoothstep((np.arange(a, b) - a + 1) / (b - a + 1))
        values[a:b] = before + (after - before) * w.reshape((-1,) + (1,) * (values.ndim - 1))


def _foot_yaws(contact: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 2) yaw of each foot against the body: a standing foot keeps the heading the body has in the middle of
    its stance (it does not turn on the floor while the body turns over it)."""
    out = np.zeros(contact.shape)
    for i in range(2):
        for a, b in _runs(contact[:, i]):
            out[a:b, i] = yaw[(a + b - 1) // 2] - yaw[a:b]
        _bridge_swings(out[:, i], contact[:, i])
    return out


def _turn_about(points: np.ndarray, centre: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(N, S, 3) points turned about the vertical through centre (N, 3) by angle (N,)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = points[..., 0] - centre[:, None, 0], points[..., 1] - centre[:, None, 1]
    out = points.copy()
    out[..., 0] = c * x - s * y + centre[:, None, 0]
    out[..., 1] = s * x + c * y + centre[:, None, 1]
    return out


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
                  floor_height, level_z: np.ndarray, step_lift: np.ndarray, jumping: np.ndarray) -> np.ndarray:
    """(N, 2) how far each foot must be raised: standing, so that its lowest sole vertex is on the floor and none
    is under it; swinging, a smooth blend between its take-off and landing lifts, with a bump that clears what
    the floor does in between (at least step_lift (N,) above the blend); in a jump (jumping (N,)) a foot is
    JUMP_CLEARANCE up from the first frame it leaves the floor to the last before it lands."""
    n = contact.shape[0]
    lift = np.zeros((n, 2))
    for i, s in enumerate(SIDES):
        floor = floor_under(floor_height, world_soles[s], level_z)
        need = (floor - local_z[s]).max(axis=1)
        clear = need + SWING_CLEARANCE
        on = contact[:, i]
        lift[:, i] = need
        for a, b in _runs(~on):
            if a == 0 and b == n:
                continue
            before_lift = need[a - 1] if a > 0 else need[b]
            after_lift = need[b] if b < n else before_lift
            u = (np.arange(a, b) - a + 1) / (b - a + 1)
            base = before_lift + (after_lift - before_lift) * _smoothstep(u)
            bump = max(0.0, float((clear[a:b] - base).max()), float(step_lift[(a + b) // 2]))
            swing = base + bump * np.sqrt(np.sin(np.pi * u))  # up and down briskly: no slow shuffle near the floor
            # never into the floor; the clearance margin comes within a few frames of lift-off and touch-down
            k = np.arange(b - a)
            ease = np.minimum(1.0, np.minimum(k + 1, b - a - k) / 4.0)
            least = np.where(jumping[a:b], JUMP_CLEARANCE, SWING_CLEARANCE * ease)
            lift[a:b, i] = np.maximum(swing, need[a:b] + least)
    return lift


def _leg_ik(local: np.ndarray, pelvis: np.ndarray, joints: np.ndarray, move_by: np.ndarray,
            foot_yaw: np.ndarray) -> None:
    """Move each ankle by move_by (N, 2, 3), world, and turn its global orientation by foot_yaw (N, 2) about the
    vertical (in place on `local`)."""
    glob, pos = forward_kinematics(local, pelvis, joints)
    for i, side in enumerate(SIDES):
        h, k, a = LEGS[side]
        sel = (np.abs(move_by[:, i]).max(axis=1) > 1e-5) | (np.abs(foot_yaw[:, i]) > 1e-6)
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
        local[sel, a] = np.swapaxes(g_knee, 1, 2) @ rot_z(foot_yaw[sel, i]) @ glob[sel, a]


def _pin_offsets(world_soles: dict[str, np.ndarray], local_z: dict[str, np.ndarray],
                 contact: np.ndarray) -> np.ndarray:
    """(N, 2, 2) horizontal ankle offsets that hold a standing foot where it landed: the sole vertex it stands on
    (its lowest) keeps its place from frame to frame; in the air the offset blends back to nothing by landing."""
    n = contact.shape[0]
    out = np.zeros((n, 2, 2))
    for i, s in enumerate(SIDES):
        v = local_z[s].argmin(axis=1)
        rows = np.arange(1, n)
        step = world_soles[s][rows, v[1:]] - world_soles[s][rows - 1, v[1:]]
        held = np.zeros(2)
        for a, b in _runs(contact[:, i]):
            held = np.zeros(2)
            for f in range(a + 1, b):
                held = held - step[f - 1]
                size = np.hypot(*held)
                if size > MAX_PIN:
                    held *= MAX_PIN / size  # past this the leg would not reach: the foot gives
                out[f, i] = held
        _bridge_swings(out[:, i], contact[:, i])
    return out


def _reach_drop(local: np.ndarray, pelvis: np.ndarray, joints: np.ndarray, move_by: np.ndarray,
                contact: np.ndarray, rate: float) -> np.ndarray:
    """(N,) how far to lower the pelvis so that every standing foot's ankle target is within the leg's reach (a
    held foot behind the body would otherwise hang in the air), smoothed."""
    _, pos = forward_kinematics(local, pelvis, joints)
    drop = np.zeros(len(pelvis))
    for i, side in enumerate(SIDES):
        h, k, a = LEGS[side]
        reach = np.linalg.norm(joints[k] - joints[h]) + np.linalg.norm(joints[a] - joints[k]) - 0.01
        target = pos[:, a] + move_by[:, i]
        flat = np.linalg.norm(target[:, :2] - pos[:, h, :2], axis=1)
        rise = pos[:, h, 2] - target[:, 2]
        need = rise - np.sqrt(np.maximum(reach ** 2 - flat ** 2, 0.0))
        drop = np.maximum(drop, np.where(contact[:, i], need, 0.0))
    window = max(1, int(0.15 * rate))
    return _moving_average(maximum_filter1d(np.maximum(drop, 0.0), window), window)


def place_person(name: str, script: PersonScript, shape: ShapedBody, stand: LocalClip, gait: LocalClip,
                 jumps: list[LocalClip], t: np.ndarray, rate: float, floor_height) -> PersonMotion:
    local, height, contact, sway = _compose(script, stand, gait, jumps, t)
    n = len(t)
    glob, pos = forward_kinematics(local, np.c_[np.zeros((n, 2)), height], shape.joints)
    soles = sole_points(shape, glob, pos)
    # a blend can lift a foot its source says is standing: a sole off the ground is not standing
    contact &= np.stack([soles[s][..., 2].min(axis=1) < CONTACT_HEIGHT for s in SIDES], axis=1)
    yaw = script.yaw
    turn = rot_z(yaw)
    root_xy = script.root_xy + np.einsum("nab,nb->na", turn[:, :2, :2], sway)
    foot_yaw = _foot_yaws(contact, yaw)
    world_soles = {}
    for i, s in enumerate(SIDES):
        turned = _turn_about(soles[s], pos[:, LEGS[s][2]], foot_yaw[:, i])
        world_soles[s] = turned[..., :2] @ np.swapaxes(turn[:, :2, :2], 1, 2) + root_xy[:, None]
    local_z = {s: soles[s][..., 2] for s in SIDES}
    pins = _pin_offsets(world_soles, local_z, contact)
    world_soles = {s: world_soles[s] + pins[:, i, None] for i, s in enumerate(SIDES)}
    step_lift = TURN_STEP_LIFT_M * (1.0 - script.gait_weight)
    lift = _foot_grounds(world_soles, local_z, contact, floor_height, script.level_z, step_lift,
                         script.jump_weight > 0)
    lower = lift.min(axis=1)
    body_lift = np.minimum(_moving_average(lower, int(0.25 * rate)), lower)
    local[:, 0] = turn @ local[:, 0]
    pelvis = np.c_[root_xy, height + body_lift]
    move = np.zeros((n, 2, 3))
    move[..., 2] = lift - body_lift[:, None]
    move[..., :2] = pins
    drop = _reach_drop(local, pelvis, shape.joints, move, contact, rate)
    pelvis[:, 2] -= drop
    move[..., 2] += drop[:, None]
    _leg_ik(local, pelvis, shape.joints, move, foot_yaw)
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


def _gait_phases(speed: np.ndarray, rate: float, gait: LocalClip) -> np.ndarray:
    """gait_phase for each bout of walking between stops (each starts and ends on the right foot)."""
    phase = np.full(len(speed), gait.left_swing_phase)
    for a, b in _runs(speed > 1e-3):
        phase[a:b] = gait_phase(speed[a:b], rate, gait)
    return phase


def _u_turn_sides(path: SmoothPath) -> np.ndarray:
    """(M,) +1 where the second person walks beside the wearer on the left of the path, -1 on the right: it
    changes sides at each U-turn, so that it stays on its side of the wearer while both turn about."""
    side = np.ones(len(path.s))
    for i, turn in path.pivots:
        if abs(turn) > np.radians(U_TURN_DEG):
            side[i:] *= -1
    return side


def _side_offsets(path: SmoothPath, clearance) -> np.ndarray:
    """(M,) how far to the side of the path (_u_turn_sides) the second person can walk beside the wearer: up to
    SIDE_GAP_M where the scene leaves room (clearance(points (P, 3)) -> distance to the nearest obstacle), never
    near a pivot other than a U-turn."""
    normal = _u_turn_sides(path)[:, None] * np.stack([-np.sin(path.yaw), np.cos(path.yaw)], axis=1)
    offset = np.full(len(path.s), SIDE_GAP_M)
    if clearance is not None:
        offset[:] = 0.0
        every = max(1, int(0.25 / PATH_SAMPLE_M))
        idx = np.arange(0, len(path.s), every)
        for o in np.linspace(0.2, SIDE_GAP_M, 4):
            p = path.xy[idx] + o * normal[idx]
            room = np.min([clearance(np.c_[p, path.level_z[idx] + h]) for h in (0.3, 1.0, 1.5)], axis=0)
            ok = idx[room >= BODY_CLEARANCE_M]
            offset[ok] = o
        offset = np.interp(np.arange(len(path.s)), idx, offset[idx])
    for i, turn in path.pivots:
        if abs(turn) <= np.radians(U_TURN_DEG):
            offset[np.abs(path.s - path.s[i]) < 2.0] = 0.0
    window = int(1.5 / PATH_SAMPLE_M)
    return _moving_average(minimum_filter1d(offset, window), window)


def _beside_vectors(offset: np.ndarray, yaw: np.ndarray, pivoting: np.ndarray) -> np.ndarray:
    """(N, 2) the second person's offset (N,) to the side of its heading: left, right after each U-turn in place
    (as _u_turn_sides); while it turns in place the offset blends from before the turn to after it, so that it
    stays where it is (and where it had no room beside there is no offset)."""
    side = np.ones(len(yaw))
    runs = _runs(pivoting)
    for a, b in runs:
        if abs(yaw[b - 1] - yaw[max(a - 1, 0)]) > np.radians(U_TURN_DEG):
            side[b:] *= -1
    vec = (offset * side)[:, None] * np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    _bridge_swings(vec, ~pivoting)
    return vec


def _step_aside_profile(need: np.ndarray, close: np.ndarray, ramp: int) -> list[tuple[int, int, np.ndarray]]:
    """Per run of `close` frames (N,) (runs closer than two ramps merged): (first, end, sideways offset there)
    holding the run's largest need (N,) throughout and easing in and out over `ramp` frames before and after, so
    that the person moves only in the ramps, at a walking pace, and stands still aside in between."""
    n = len(need)
    close = maximum_filter1d(close, 2 * ramp + 1) if ramp else close
    out = []
    for a, b in _runs(close):
        a0, b0 = min(a + ramp, n), max(b - ramp, 0)  # the run itself, without the merging margin
        peak = need[a:b].max() + 0.02
        f = np.arange(a, b)
        profile = peak * _smoothstep((f - a + 1) / max(a0 - a, 1)) * _smoothstep((b - f) / max(b - b0, 1))
        out.append((a, b, profile))
    return out


def _keep_apart(xy2: np.ndarray, xy_w: np.ndarray, yaw_w: np.ndarray, level: np.ndarray, clearance,
                rate_hz: float) -> np.ndarray:
    """The second person's root (N, 2) stepped aside, to the side of the wearer's (smoothed) heading it is on at
    the closest moment (or the side with more room), to KEEP_APART_M, wherever the scripted pair would come closer
    than STEP_ASIDE_AT_M: when the wearer walks past where it stands, or catches up at a corner
    (_step_aside_profile: it steps over and waits there)."""
    out = xy2.copy()
    ramp = int(STEP_ASIDE_S * rate_hz)
    # the wearer's heading over the time of a step aside: a corner turned meanwhile does not swing the step about
    heading = np.stack([_moving_average(np.cos(yaw_w), 2 * ramp), _moving_average(np.sin(yaw_w), 2 * ramp)], axis=1)
    heading /= np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-heading[:, 1], heading[:, 0]], axis=1)
    for _ in range(4):
        d = out - xy_w
        lateral = (d * normal).sum(1)
        along = (d * heading).sum(1)
        need = np.sqrt(np.maximum(KEEP_APART_M ** 2 - along ** 2, 0.0)) - np.abs(lateral)
        close = np.hypot(along, lateral) < STEP_ASIDE_AT_M
        if not close.any():
            break
        moved = out.copy()
        for a, b, push in _step_aside_profile(need, close, ramp):
            worst = a + int(np.argmax(need[a:b]))
            own_side = np.sign(lateral[worst]) or 1.0
            options = []
            for side in (own_side, -own_side):
                cand = out[a:b] + (side * push)[:, None] * normal[a:b]
                room = (np.inf if clearance is None else
                        min(clearance(np.c_[cand, level[a:b] + h]).min() for h in (0.3, 1.0, 1.5)))
                options.append((room, cand))
                if room >= BODY_CLEARANCE_M:
                    break
            best = options[0][1] if options[0][0] >= BODY_CLEARANCE_M else max(options, key=lambda o: o[0])[1]
            moved[a:b] = best
        out = moved
    return out


def script_capture(route_xyz: np.ndarray, floor_height, start_xy, start_yaw: float, duration_s: float, seed: int,
                   rate_hz: float = 100.0, body=None, clearance=None) -> TwoPersonMotion:
    """Both people's SMPL motion at rate_hz; route_xyz (K, 3) waypoints (the walk goes start -> route -> start).
    floor_height(x, y) -> z, vectorised; in a scene with several storeys give it a third argument,
    floor_height(x, y, near_z), near_z being the route's floor height where the person is: it picks the storey.
    clearance(points (P, 3)) -> distance to the nearest obstacle, where given, keeps the side-by-side walk clear."""
    from hisc4d.body.layer import BodyModel  # torch is only needed here, when no body model is passed
    body = body or BodyModel.load()
    rng = np.random.default_rng(seed)
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) / rate_hz
    start_xy = np.asarray(start_xy, float)
    route_xyz = np.asarray(route_xyz, float)
    points = np.vstack([np.r_[start_xy, route_xyz[0, 2]], route_xyz, np.r_[start_xy, route_xyz[-1, 2]]])
    points = points[np.r_[True, np.linalg.norm(np.diff(points[:, :2], axis=0), axis=1) > 1e-6]]
    path = smooth_path(points[:, :2], points[:, 2])

    a_pose_s = rng.uniform(2.2, 3.0)
    start_jump_at = a_pose_s
    jump_len = 2 * JUMP_HALF_WINDOW_S
    walk_from = start_jump_at + jump_len + 0.3
    end_jump_at = duration_s - jump_len - 0.5
    walk_until = end_jump_at - 0.5
    walk_time = walk_until - walk_from
    if walk_time < 6.0:
        raise ValueError(f"a {duration_s:.1f} s capture leaves {walk_time:.1f} s to walk; give at least "
                         f"{duration_s + 6.0 - walk_time:.1f} s")
    cruise = _cruise_for(path, start_yaw, start_yaw, walk_time - 1.0, rate_hz)  # a second to spare for the other
    plan = plan_walk(path, start_yaw, start_yaw, cruise, rate_hz)
    walk_end = walk_from + plan.duration_s

    shapes = [ShapedBody.of(body, _random_betas(rng)) for _ in range(2)]
    gaits = [gait_cycle(body, s) for s in shapes]
    jumps = [jump_clip(shapes[0], apex)[0] for apex in JUMP_APEXES_S]
    stands = [a_pose(n, s) for s in shapes]
    walk_span = walk_end - walk_from

    def at_fraction(x: float) -> float:
        return walk_from + x * walk_span

    def executed(p: WalkPlan, tau: np.ndarray, rest_xy, rest_yaw):
        """The plan at plan times tau (s; < 0 before it, past its end after), standing at rest_xy otherwise."""
        f = np.clip(np.round(tau * rate_hz).astype(int), 0, len(p.s) - 1)
        inside = (tau >= 0) & (tau < p.duration_s)
        xy = p.xy[f].copy()
        before = tau < 0
        xy[before] = rest_xy
        yaw = np.where(before, rest_yaw, p.yaw[f])
        return xy, yaw, p.level_z[f], inside & p.pivoting[f], p.u[f]

    def person_script(xy, yaw, level, pivoting, gait, wave, jump=None):
        speed = _moving_average(np.linalg.norm(np.gradient(xy, axis=0), axis=1) * rate_hz, int(0.2 * rate_hz))
        speed[pivoting] = 0.0
        jw, jf, ji = jump if jump is not None else (np.zeros(n), np.zeros(n), np.full(n, -1))
        return PersonScript(gait_weight=_smoothstep(speed / 0.5), gait_phase=_gait_phases(speed, rate_hz, gait),
                            jump_weight=jw, jump_frame=jf, jump_clip_index=ji, wave_weight=wave, root_xy=xy,
                            yaw=yaw, level_z=level, feet_down=_turn_steps(pivoting, yaw))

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
    xy_w, yaw_w, level_w, pivot_w, u_w = executed(plan, t - walk_from, start_xy, start_yaw)
    wearer_script = person_script(xy_w, yaw_w, level_w, pivot_w, gaits[0], _ramp(t, *wearer_wave, 0.4),
                                  (jump_weight, jump_frame, jump_index))

    # second person: starts 5 m along the route (straight ahead is the marker), leads, walks beside the wearer in
    # the middle, and ends where it started: on the way back if the route returns past it, else after the start
    route_len = float(path.u[-1])
    ahead = min(5.0, 0.25 * route_len)
    returns_past = cut_polyline(points, route_len - ahead, route_len)[0]
    if np.linalg.norm(returns_past[:2] - cut_polyline(points, 0.0, ahead)[-1, :2]) < 0.3:
        own = cut_polyline(points, ahead, route_len - ahead)
        lead_end = -ahead
    else:
        own = np.vstack([cut_polyline(points, ahead, route_len), cut_polyline(points, 0.0, ahead)[1:]])
        lead_end = ahead
    path2 = smooth_path(own[:, :2], own[:, 2], u0=ahead)
    second_start = path2.xy[0]
    plan2 = plan_walk(path2, start_yaw, start_yaw, cruise, rate_hz)
    side_room = np.interp(plan.u, path2.u, _side_offsets(path2, clearance))
    q = plan.s / path.length
    # half-way beside the wearer at 0.4 and 0.7 of the walk; moving over in steps, not sliding sideways
    side_weight = (_smoothstep((q - 0.4 + SIDE_RAMP / 2) / SIDE_RAMP)
                   * _smoothstep((0.7 + SIDE_RAMP / 2 - q) / SIDE_RAMP))
    mid = np.sign(lead_end) * 3.0
    lead = np.interp(q, [0.0, 0.12, 0.4, 0.7, 0.88, 1.0], [ahead, 3.0, 3.0, mid, mid, lead_end])
    beside = np.sqrt(np.maximum(SIDE_GAP_M ** 2 - side_room ** 2, 0.0))  # one behind the other where it is narrow
    lead = (1 - side_weight) * lead + side_weight * beside * np.sign(lead_end)
    target_tau = np.interp(plan.u + lead, plan2.u, np.arange(len(plan2.u)) / rate_hz)
    walking = t >= walk_from
    target_tau = np.r_[target_tau, np.full(max(0, int(walking.sum()) - len(target_tau)), plan2.duration_s)]
    # follow the target plan time at up to 1.3 x the plan's pace, slowing to 0.5 x walking (to fall behind the
    # wearer in time) and to 0.7 x turning in place, so that turns keep their steps
    tau2 = np.zeros(int(walking.sum()))
    for f in range(1, len(tau2)):
        slowest = 0.7 if plan2.pivoting[min(int(tau2[f - 1] * rate_hz), len(plan2.s) - 1)] else 0.5
        pace = np.clip(1.0 + 2.0 * (target_tau[f] - tau2[f - 1]), slowest, 1.3)
        tau2[f] = min(tau2[f - 1] + pace / rate_hz, plan2.duration_s)
    tau_second = np.full(n, -1.0)
    tau_second[walking] = tau2
    xy2, yaw2, level2, pivot2, _ = executed(plan2, tau_second, second_start, start_yaw)
    beside_w = np.interp(t - walk_from, np.arange(len(plan.u)) / rate_hz, side_weight * side_room, left=0, right=0)
    xy2 = xy2 + _beside_vectors(beside_w, yaw2, pivot2)
    xy2 = _keep_apart(xy2, xy_w, yaw_w, level2, clearance, rate_hz)
    second_wave = (at_fraction(0.18), at_fraction(0.18) + 2.5)
    second_script = person_script(xy2, yaw2, level2, pivot2, gaits[1], _ramp(t, *second_wave, 0.4))

    wearer = place_person("wearer", wearer_script, shapes[0], stands[0], gaits[0], jumps, t, rate_hz,
                          floor_height)
    second = place_person("second", second_script, shapes[1], stands[1], gaits[1], [], t, rate_hz, floor_height)

    def apex(at: float) -> float:
        on = (t >= at) & (t <= at + jump_len)
        return float(t[on][np.argmax(wearer.pelvis[on, 2])])

    on_side = walk_from + np.flatnonzero(side_weight > 0.5) / rate_hz
    side = (float(on_side[0]), float(on_side[-1])) if on_side.size else (walk_from, walk_from)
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
