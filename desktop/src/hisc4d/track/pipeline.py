"""The tracking stage: the second person found, followed and placed, from the sync stage's outputs, a LiDAR
trajectory and the static map; writes persons/second/{points,baseline1,baseline2}.npz and track.json."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hisc4d.body.layer import BodyModel
from hisc4d.calib.calibrate import read_calibration
from hisc4d.capture.folder import Capture
from hisc4d.errors import HiscError, file_error
from hisc4d.localize.imu_pose import fit_betas_to_skeleton, place, read_resampled, rest_joints, suit_smpl
from hisc4d.metrics.results import PERSONS_DIR, POINTS_FILE, PersonResult, load_person
from hisc4d.slam.trajectory import Trajectory
from hisc4d.track.association import Track, TrackParams, gap_filled_offset, track
from hisc4d.track.background import SeenThrough, StaticMap
from hisc4d.track.detector import ClusterDetector, Detector
from hisc4d.track.frames import to_sensor, world_frames
from hisc4d.track.second_person import IcpParams, icp_translation, posed, refine_yaw
from hisc4d.track.wearer_body import WearerBody

ROLE = "second"
TRACK_FILE = "track.json"


@dataclass
class TrackConfig:
    static_voxel_m: float = 0.05   # the static map's voxels (dilated by one): returns within them are the scene
    static_tolerance_m: float = 0.1  # ... and returns this near a map point
    static_beams: float = 3.0      # ... or, far away, this many beam spacings at their range
    seen_through_every: int = 4    # every this many frames tell which map points were seen through (0: none)
    seen_through_frames: int = 2   # ... map points seen through in this many are not the scene
    crop_radius_m: float = 0.6     # the person's points: dynamic returns this near (horizontally) its position
    wearer_margin_m: float = 0.08  # returns this near the wearer's placed mesh (Baseline 2) are the wearer
    track: TrackParams = field(default_factory=TrackParams)
    icp: IcpParams = field(default_factory=IcpParams)
    refine_yaw: bool = True


@dataclass
class Tracking:
    baseline1: PersonResult
    baseline2: PersonResult
    times_s: np.ndarray
    counts: np.ndarray
    points_sensor: np.ndarray      # (sum counts, 3)
    pixels: np.ndarray             # (sum counts,) their range-image pixels, row * columns + column
    world_T_lidar: np.ndarray      # (F, 4, 4)
    track: Track
    report: dict

    def points_world(self) -> list[np.ndarray]:
        out, start = [], 0
        for i, n in enumerate(self.counts):
            p = self.points_sensor[start:start + n]
            out.append(p @ self.world_T_lidar[i, :3, :3].T + self.world_T_lidar[i, :3, 3])
            start += n
        return out


def world_T_trajectory(traj: Trajectory, world_T_lidar0: np.ndarray) -> np.ndarray:
    """The trajectory's world carried onto W by its first pose (the first scan, which the calibration placed)."""
    return world_T_lidar0 @ np.linalg.inv(traj.poses[0])


def kept_returns(static: StaticMap, wearer: WearerBody, frame: int, points: np.ndarray,
                 sensor_position: np.ndarray) -> np.ndarray:
    """Mask of the points (n, 3) in W of a frame that are neither the scene nor the wearer: the returns the person's
    crop is taken from, and the body vertices that such a crop can hold."""
    keep = static.dynamic(points, sensor_position)
    keep[keep] = wearer.outside(frame, points[keep], sensor_position)
    return keep


def track_second_person(capture: Capture, out_dir: Path, traj: Trajectory, map_points: np.ndarray,
                        config: TrackConfig = TrackConfig(), body: BodyModel | None = None,
                        detector: Detector | None = None, progress: bool = True) -> Tracking:
    """traj: the LiDAR trajectory the sync stage used (its world); map_points: the static map in the same world."""
    out_dir = Path(out_dir)
    calib = read_calibration(out_dir)
    if ROLE not in calib.get("world_T_suit", {}):
        raise file_error(out_dir / "calib.json", "no world_T_suit of the second person")
    detector = detector or ClusterDetector()
    body = body or BodyModel.load()
    bvh, times, valid = read_resampled(out_dir / f"{ROLE}_at_lidar.npz")
    betas, bone_rms = fit_betas_to_skeleton(bvh, body)
    pelvis_rest = rest_joints(body, betas)[0]
    s_poses, s_trans = suit_smpl(bvh, body, betas)
    w_T_suit = np.array(calib["world_T_suit"][ROLE])
    w_T_traj = world_T_trajectory(traj, np.array(calib["world_T_lidar0"]))
    scene = map_points @ w_T_traj[:3, :3].T + w_T_traj[:3, 3]
    if config.seen_through_every > 0:  # the map holds whoever stood still while it was built
        seen_through = SeenThrough(scene, np.sort(np.radians(calib["beam_altitudes_deg"])), int(calib["columns"]))
        for f in tqdm(world_frames(capture, traj, w_T_traj, times[::config.seen_through_every]),
                      total=len(times[::config.seen_through_every]), desc="track: seen through",
                      disable=not progress):
            seen_through.add(f.points, f.world_T_lidar)
        scene = seen_through.static_points(config.seen_through_frames)
    transient = len(map_points) - len(scene)
    static = StaticMap.of_points(scene, config.static_voxel_m, 2 * np.pi / int(calib["columns"]),
                                 config.static_beams, config.static_tolerance_m)
    world_traj = traj.transformed(w_T_traj)
    wearer_path = out_dir / PERSONS_DIR / "wearer" / "baseline2.npz"
    if not wearer_path.is_file():
        raise file_error(wearer_path, "no Baseline 2 of the wearer (run the localisation first)")
    wearer_result = load_person(wearer_path)
    if len(wearer_result.lidar_time_s) != len(times) or not np.allclose(wearer_result.lidar_time_s, times, atol=1e-6):
        raise file_error(wearer_path, f"its frames are not the {len(times)} LiDAR frames of {ROLE}_at_lidar.npz")
    wearer = WearerBody(body, wearer_result, config.wearer_margin_m)
    wearer_xy = (wearer_result.trans + rest_joints(body, wearer_result.betas)[0])[:, :2]
    wearer_xy[~wearer_result.valid] = np.nan
    n = len(times)
    world_T_lidar = world_traj.at(times)
    boxes: list[list] = [[] for _ in range(n)]
    dynamic: list[np.ndarray] = [np.zeros((0, 3), np.float32) for _ in range(n)]
    dynamic_pixels: list[np.ndarray] = [np.zeros(0, np.int64) for _ in range(n)]
    seen = np.zeros(n, bool)
    for f in tqdm(world_frames(capture, traj, w_T_traj, times), total=n, desc="track: frames", disable=not progress):
        keep = kept_returns(static, wearer, f.index, f.points, f.world_T_lidar[:3, 3])
        d = f.points[keep]
        dynamic[f.index], dynamic_pixels[f.index] = d.astype(np.float32), f.pixels[keep]
        world_T_lidar[f.index] = f.world_T_lidar
        boxes[f.index] = detector.detect(d, f.world_T_lidar[:3, 3])
        seen[f.index] = True
    if not seen.any():
        raise HiscError(f"{capture.root}: no LiDAR frame falls on the trajectory's times")
    rate = 1.0 / float(np.median(np.diff(times)))

    p1, t1 = place(s_poses, s_trans, w_T_suit, pelvis_rest)
    try:
        tr = track(boxes, (t1 + pelvis_rest)[:, :2], rate, config.track, wearer_xy)
    except ValueError as exc:
        raise HiscError(f"{capture.root}: the second person was not found ({exc})") from None
    yaw = 0.0
    p2, t2 = p1, t1
    if config.refine_yaw and tr.accepted.sum() >= 3:
        p2, t2, yaw = refine_yaw(s_poses, s_trans, w_T_suit, pelvis_rest, t1 + pelvis_rest, tr.box_xy, tr.accepted,
                                 tr.start_frame)
        tr = track(boxes, (t2 + pelvis_rest)[:, :2], rate, config.track, wearer_xy)

    # Baseline 1: the suit alone, its start put on the person's first box
    t1 = t1.copy()
    t1[:, :2] += tr.box_xy[tr.start_frame] - (t1 + pelvis_rest)[tr.start_frame, :2]
    # the tracked position with the suit's height, then ICP of the visible vertices per frame
    suit_xy = (t2 + pelvis_rest)[:, :2]
    t2 = t2.copy()
    t2[:, :2] = tr.position_xy - pelvis_rest[:2]
    crops, crop_pixels = [], []
    for i in range(n):
        d = dynamic[i]
        near = np.linalg.norm(d[:, :2] - tr.position_xy[i], axis=1) <= config.crop_radius_m
        crops.append(d[near].astype(np.float64))
        crop_pixels.append(dynamic_pixels[i][near])
    verts, _ = posed(body, p2, t2, betas)
    alt, cols = np.array(calib["beam_altitudes_deg"]), int(calib["columns"])
    shifts = np.zeros((n, 3))
    placed = np.zeros(n, bool)
    for i in tqdm(range(n), desc="track: ICP", disable=not progress):
        if len(crops[i]) < config.icp.min_points:
            continue
        kept = partial(kept_returns, static, wearer, i, sensor_position=world_T_lidar[i][:3, 3])
        s, pairs = icp_translation(verts[i], world_T_lidar[i], crops[i], alt, cols, config.icp, kept)
        if pairs >= config.icp.min_pairs:
            shifts[i], placed[i] = s, True
    t2 = t2 + shifts
    if placed.any():
        # frames without ICP: the suit's motion from the ICP-placed frames around them (a box's centre is that of
        # the side in view, up to 0.4 m from the pelvis; the registered body is not)
        offset = gap_filled_offset(placed, (t2 + pelvis_rest)[:, :2], suit_xy, rate, config.track)
        t2[~placed, :2] = (suit_xy + offset)[~placed] - pelvis_rest[:2]

    use = valid & seen
    b1 = PersonResult(ROLE, "baseline1", times, p1, t1, betas, valid)
    b2 = PersonResult(ROLE, "baseline2", times, p2, t2, betas, use)
    counts = np.array([len(c) for c in crops])
    sensor = [to_sensor(world_T_lidar[i], crops[i]) for i in range(n)]
    points = np.concatenate(sensor) if counts.sum() else np.zeros((0, 3))
    report = {"frames": int(n), "frames_with_scan": int(seen.sum()), "map_points_seen_through": int(transient),
              "frames_with_candidates": int(sum(bool(b) for b in boxes)),
              "frames_tracked": int(tr.accepted.sum()), "start_frame": int(tr.start_frame),
              "start_xy_m": tr.box_xy[tr.start_frame].tolist(), "yaw_refinement_deg": float(np.degrees(yaw)),
              "icp_frames": int(placed.sum()), "mean_points": float(counts[counts > 0].mean()) if counts.any() else 0.0,
              "betas": betas.tolist(), "bone_length_rms_m": bone_rms,
              "detector": type(detector).__name__, "config": asdict(config)}
    pixels = np.concatenate(crop_pixels) if counts.sum() else np.zeros(0, np.int64)
    return Tracking(b1, b2, times, counts, points, pixels, world_T_lidar, tr, report)


def write_tracking(t: Tracking, out_dir: Path) -> list[Path]:
    out_dir = Path(out_dir)
    paths = [t.baseline1.save(out_dir), t.baseline2.save(out_dir)]
    path = out_dir / PERSONS_DIR / ROLE / POINTS_FILE
    np.savez(path, lidar_time_s=t.times_s, counts=t.counts, points=t.points_sensor.astype(np.float32),
             world_T_lidar=t.world_T_lidar, pixels=t.pixels)
    np.savez(out_dir / "track.npz", accepted=t.track.accepted, box_xy=t.track.box_xy,
             position_xy=t.track.position_xy, offset_xy=t.track.offset_xy)
    (out_dir / TRACK_FILE).write_text(json.dumps(t.report, indent=1))
    return paths + [path, out_dir / TRACK_FILE]
