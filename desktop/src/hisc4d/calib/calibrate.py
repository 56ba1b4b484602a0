"""R_WL from the ground and marker planes of the first scans, R_WI, and the origin at the wearer's feet (paper Sec.
4.2). W: the wearer's right, front and up at the start (X, Y, Z), origin on the ground between the ankles."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from hisc4d.calib.planes import Plane, find_planes
from hisc4d.capture.folder import Capture
from hisc4d.capture.performer import AXIS_UNIT_M, PerformerMotion
from hisc4d.errors import HiscError, file_error
from hisc4d.mocap.bvh import forward_kinematics
from hisc4d.paths import COMMON_DIR

CALIB_FILE = "calib.json"
# The paper's R_WI, applied to the suit's right-handed Y-up frame (X left, Z forward): W = (right, front, up).
R_WI_PAPER = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
AXES = {"front": (1, 1.0), "back": (1, -1.0), "right": (0, 1.0), "left": (0, -1.0)}


@dataclass
class CalibConfig:
    """Every choice of the calibration; a JSON file's "calib" object overrides any of them. Vectors and planes are in
    the sensor frame of the first scan."""
    frames: int = 1                  # first scans stacked (the wearer stands still in A-pose)
    min_range_m: float = 0.8         # nearer returns are the wearer's own body
    max_range_m: float = 15.0
    ransac_distance_m: float = 0.03
    max_planes: int = 8
    voxel_m: float = 0.05
    up_hint: list | None = None      # default: the IMU's gravity over the first imu_rest_s
    imu_rest_s: float = 0.5
    max_ground_tilt_deg: float = 20.0
    ground_plane: list | None = None  # [a, b, c, d], a p + b q + c r + d = 0: overrides the RANSAC choice
    marker_normal: list | None = None  # overrides the RANSAC choice
    marker_axis: str = "front"        # which way the marker normal (from the wearer towards it) points: front,
    max_marker_tilt_deg: float = 15.0  # back, left or right
    lidar_from_feet_m: list | None = None  # (right, front) of the LiDAR from the ankles' midpoint: default from
    paper_lidar_from_feet_m: tuple = (0.0, 0.2)  # the wearer's skeleton and the mount, else the paper's
    r_wi: list | None = None          # overrides R_WI (3 x 3)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "config") -> "CalibConfig":
        unknown = set(doc) - {f.name for f in fields(cls)}
        if unknown:
            raise HiscError(f"{source}: unknown calib setting(s) {', '.join(sorted(unknown))}")
        cfg = cls(**doc)
        if cfg.marker_axis not in AXES:
            raise HiscError(f"{source}: marker_axis must be one of {', '.join(AXES)}")
        return cfg


@dataclass
class Calibration:
    world_T_lidar0: np.ndarray  # (4, 4) R_WL with its translation: points of the first scan into W
    ground: Plane               # in the sensor frame, normal up
    marker: Plane | None
    up_hint: np.ndarray
    lidar_height_m: float
    lidar_from_feet_m: np.ndarray  # (2,) right, front
    r_wi: np.ndarray            # (3, 3) the paper's
    world_T_suit: dict          # role -> (4, 4): suit coordinates (m, Y up) into W, heading and feet at the start
    sources: dict               # what decided each part: "ransac", "config", "skeleton", "paper"
    beam_altitudes_deg: np.ndarray  # the sensor's beams and columns (for visibility in the metrics)
    columns: int

    def to_json(self) -> dict:
        def plane(p: Plane | None):
            return None if p is None else {"normal": p.normal.tolist(), "offset": p.offset, "inliers": p.inliers,
                                           "extent_m": p.extent_m}

        return {"world_T_lidar0": self.world_T_lidar0.tolist(), "R_WL": self.world_T_lidar0[:3, :3].tolist(),
                "ground": plane(self.ground), "marker": plane(self.marker), "up_hint": self.up_hint.tolist(),
                "lidar_height_m": self.lidar_height_m, "lidar_from_feet_m": self.lidar_from_feet_m.tolist(),
                "R_WI": self.r_wi.tolist(), "world_T_suit": {k: v.tolist() for k, v in self.world_T_suit.items()},
                "sources": self.sources, "beam_altitudes_deg": self.beam_altitudes_deg.tolist(),
                "columns": self.columns}


def imu_up(capture: Capture, t0_s: float, rest_s: float) -> np.ndarray | None:
    """Gravity's opposite in the sensor frame: the accelerometer's mean over the first rest_s (it reads +g up)."""
    imu = capture.imu()
    if len(imu.ts) == 0:
        return None
    t = imu.ts.astype(np.float64) * 1e-9
    near = (t >= t0_s - 0.5) & (t <= t0_s + rest_s)
    if not near.any():
        near = t <= t[0] + rest_s
    a = imu.accel[near].mean(axis=0)
    up = capture.info.imu_to_sensor_transform[:3, :3] @ a
    return up / np.linalg.norm(up)


def choose_ground(planes: list[Plane], up: np.ndarray, max_tilt_deg: float) -> Plane | None:
    """The floor: among planes within max_tilt_deg of level that lie below the sensor, the one with most points."""
    best = None
    for p in planes:
        q = p if p.normal @ up > 0 else p.flipped()
        if q.normal @ up < np.cos(np.radians(max_tilt_deg)) or q.offset <= 0.3:
            continue
        if best is None or q.inliers > best.inliers:
            best = q
    return best


def choose_marker(planes: list[Plane], up: np.ndarray, front_hint: np.ndarray, max_tilt_deg: float) -> Plane | None:
    """The marker: a vertical plane within 45 degrees of the way the sensor looks, the nearest; its normal is
    turned to point from the sensor towards it."""
    best = None
    for p in planes:
        if abs(p.normal @ up) > np.sin(np.radians(max_tilt_deg)):
            continue
        q = p if p.offset < 0 else p.flipped()  # n . 0 + d < 0: the normal points from the sensor to the plane
        if q.normal @ front_hint < np.cos(np.radians(45.0)):
            continue
        if best is None or abs(q.offset) < abs(best.offset):
            best = q
    return best


def lidar_from_feet(motion: PerformerMotion, mount: dict, frames: int = 50) -> np.ndarray:
    """(right, front) of the LiDAR from the ankles' midpoint, over the first frames: the head joint and the rig's
    mount from the suit's skeleton, in the body's own heading (X left, Y up, Z forward)."""
    n = min(frames, motion.frames)
    pose = forward_kinematics(motion.bvh, slice(0, n), scale=AXIS_UNIT_M)
    names = motion.bvh.names
    head, lf, rf = names.index("Head"), names.index("LeftFoot"), names.index("RightFoot")
    mount_head = np.array([0.0, mount["above_head_joint_m"], mount["forward_of_head_joint_m"]])
    lidar = pose.positions[:, head] + np.einsum("fab,b->fa", pose.rotations[:, head], mount_head)
    feet = 0.5 * (pose.positions[:, lf] + pose.positions[:, rf])
    heading = suit_heading(motion, n)
    d = (lidar - feet).mean(axis=0)
    c, s = np.cos(heading), np.sin(heading)
    fwd = np.array([s, 0.0, c])
    left = np.array([c, 0.0, -s])
    return np.array([-(d @ left), d @ fwd])


def suit_heading(motion: PerformerMotion, frames: int = 50) -> float:
    """The body's heading at the start about the suit's Y axis (0: facing +Z), from the hips' rotation."""
    n = min(frames, motion.frames)
    pose = forward_kinematics(motion.bvh, slice(0, n), scale=AXIS_UNIT_M)
    fwd = pose.rotations[:, 0] @ np.array([0.0, 0.0, 1.0])
    f = fwd.mean(axis=0)
    return float(np.arctan2(f[0], f[2]))


def world_T_suit(motion: PerformerMotion, r_wi: np.ndarray, frames: int = 50) -> np.ndarray:
    """Suit coordinates (metres, Y up) into W: the heading at the start turned onto +Z, then R_WI; the origin at
    the ankles' midpoint on the suit's floor (Y = 0)."""
    n = min(frames, motion.frames)
    pose = forward_kinematics(motion.bvh, slice(0, n), scale=AXIS_UNIT_M)
    names = motion.bvh.names
    feet = 0.5 * (pose.positions[:, names.index("LeftFoot")] + pose.positions[:, names.index("RightFoot")]).mean(0)
    feet[1] = 0.0
    h = suit_heading(motion, frames)
    c, s = np.cos(-h), np.sin(-h)
    turn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about +Y by -heading
    out = np.eye(4)
    out[:3, :3] = r_wi @ turn
    out[:3, 3] = -out[:3, :3] @ feet
    return out


def calibrate(capture: Capture, config: CalibConfig = CalibConfig()) -> Calibration:
    pts, t0 = [], None
    for scan in capture.scans(stop=config.frames):
        p, _ = scan.points(config.min_range_m)
        pts.append(p[np.linalg.norm(p, axis=1) <= config.max_range_m])
        t0 = scan.start_time_s if t0 is None else t0
    if not pts:
        raise HiscError(f"{capture.root}: no LiDAR scan to calibrate from")
    points = np.concatenate(pts)
    sources = {}
    up = np.asarray(config.up_hint, float) if config.up_hint is not None else imu_up(capture, t0, config.imu_rest_s)
    sources["up_hint"] = "config" if config.up_hint is not None else "imu"
    if up is None:
        up, sources["up_hint"] = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2), "rig tilt (no IMU)"
    up = up / np.linalg.norm(up)
    planes = find_planes(points, config.max_planes, config.ransac_distance_m, voxel_m=config.voxel_m)
    if config.ground_plane is not None:
        a = np.asarray(config.ground_plane, float)
        ground = Plane(a[:3] / np.linalg.norm(a[:3]), float(a[3] / np.linalg.norm(a[:3])), 0, np.zeros(3), 0.0)
        ground = ground if ground.offset > 0 else ground.flipped()  # the normal up: the sensor is above the floor
        sources["ground"] = "config"
    else:
        ground = choose_ground(planes, up, config.max_ground_tilt_deg)
        sources["ground"] = "ransac"
        if ground is None:
            raise HiscError(f"{capture.root}: no ground plane within {config.max_ground_tilt_deg} deg of level in "
                            f"the first {config.frames} scan(s); give calib.ground_plane in the config")
    g = ground.normal
    front_hint = np.array([1.0, 0.0, 0.0]) - g[0] * g  # the sensor's +X looks ahead of the wearer
    front_hint /= np.linalg.norm(front_hint)
    marker = None
    if config.marker_normal is not None:
        m = np.asarray(config.marker_normal, float)
        sources["marker"] = "config"
    else:
        marker = choose_marker(planes, g, front_hint, config.max_marker_tilt_deg)
        if marker is None:
            raise HiscError(f"{capture.root}: no vertical marker plane ahead of the wearer in the first scan(s); "
                            "give calib.marker_normal in the config")
        m = marker.normal
        sources["marker"] = "ransac"
    m = m - (m @ g) * g  # exactly level, so that R_WL is a rotation
    m /= np.linalg.norm(m)
    axis, sign = AXES[config.marker_axis]
    y = sign * m if axis == 1 else np.cross(g, sign * m)  # the wearer's front
    x = np.cross(y, g)                                    # s = m x g: the wearer's right
    rot = np.vstack([x, y, g])
    r_wi = np.asarray(config.r_wi, float) if config.r_wi is not None else R_WI_PAPER
    rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
    wearer = capture.performers.get("wearer")
    if config.lidar_from_feet_m is not None:
        feet_xy, sources["origin"] = np.asarray(config.lidar_from_feet_m, float), "config"
    elif wearer is not None:
        feet_xy, sources["origin"] = lidar_from_feet(wearer, rig["lidar_mount"]), "skeleton and mount"
    else:
        feet_xy, sources["origin"] = np.asarray(config.paper_lidar_from_feet_m, float), "paper"
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = (feet_xy[0], feet_xy[1], ground.offset)
    suits = {role: world_T_suit(m_, r_wi) for role, m_ in capture.performers.items()}
    return Calibration(t, ground, marker, up, float(ground.offset), feet_xy, r_wi, suits, sources,
                       np.asarray(capture.info.beam_altitude_angles, float), int(capture.info.columns_per_frame))


def write_calibration(cal: Calibration, out_dir: Path, config: CalibConfig) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = cal.to_json()
    doc["config"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(config).items()}
    path = out_dir / CALIB_FILE
    path.write_text(json.dumps(doc, indent=1))
    return path


def read_calibration(out_dir: Path) -> dict:
    path = Path(out_dir) / CALIB_FILE
    if not path.is_file():
        raise file_error(path, "no calibration (run `hisc4d sync CAPTURE -o OUT` first)")
    return json.loads(path.read_text())
