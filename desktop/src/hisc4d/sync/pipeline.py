"""The sync stage: jumps in the LiDAR trajectory height and in each performer's height (the wearer's at the point
where its skeleton carries the LiDAR, the second person's hips), each suit's clock, and both performers resampled at
the LiDAR frame times; cached in OUT as sync.json and one npz per performer."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from hisc4d.capture.folder import Capture
from hisc4d.capture.trajectory import Trajectory
from hisc4d.errors import HiscError, file_error
from hisc4d.paths import COMMON_DIR
from hisc4d.sync.align import JumpAlignment, align_jump
from hisc4d.sync.clock import ClockModel, clock_via_receive_times, fit_clock, match_apexes
from hisc4d.sync.jump_scans import refine_jump_poses
from hisc4d.sync.jumps import Apex, JumpParams, find_apexes
from hisc4d.sync.resample import MAX_GAP_S, resample

SYNC_FILE = "sync.json"


@dataclass
class SyncConfig:
    """Every choice of the stage; a JSON file's "sync" object overrides any of them."""
    jumps: JumpParams = field(default_factory=JumpParams)
    lidar_up: tuple[float, float, float] = (0.0, 0.0, 1.0)  # gravity-aligned odometry: +Z is up
    match_tolerance_s: float = 0.3
    max_gap_s: float = MAX_GAP_S
    wearer_point: str = "sensor"    # "sensor": the suit's head joint + the rig's LiDAR mount; "hips": the paper's
    align_half_window_s: float = 0.3  # the wearer's matched jumps aligned over this much around each apex; 0: off
    align_search_s: float = 0.04
    jump_scans: bool = True         # the LiDAR's poses through each jump re-registered from its scans (jump_scans.py)

    @classmethod
    def from_dict(cls, doc: dict, source: str = "config") -> "SyncConfig":
        doc = dict(doc)
        jump_names = {f.name for f in fields(JumpParams)}
        jump = {k: doc.pop(k) for k in list(doc) if k in jump_names}
        known = {f.name for f in fields(cls)} - {"jumps"}
        unknown = set(doc) - known
        if unknown:
            raise HiscError(f"{source}: unknown sync setting(s) {', '.join(sorted(unknown))}")
        cfg = cls(JumpParams(**jump), **doc)
        if np.linalg.norm(cfg.lidar_up) == 0:
            raise HiscError(f"{source}: lidar_up must not be zero")
        if cfg.wearer_point not in ("sensor", "hips"):
            raise HiscError(f"{source}: wearer_point must be \"sensor\" or \"hips\", not {cfg.wearer_point!r}")
        return cfg


@dataclass
class PerformerSync:
    name: str
    clock: ClockModel
    apexes: list[Apex]
    pairs: list[tuple[Apex, Apex]]
    frames: int
    dropped_frames: int
    mocap_span_s: tuple[float, float]
    point: str = "hips"                 # which height of the suit's skeleton was used
    heights_m: np.ndarray | None = None
    alignments: list[JumpAlignment] = field(default_factory=list)  # per pair, when the jumps' shapes were aligned


@dataclass
class SyncResult:
    lidar_apexes: list[Apex]
    lidar_times_s: np.ndarray
    lidar_heights_m: np.ndarray
    performers: dict[str, PerformerSync]
    trajectory_source: str           # the trajectory file (later stages read it again)
    warnings: list[str]
    jump_scans_registered: int = 0   # scans whose poses the jump scans replaced (jump_scans.py)

    def to_json(self) -> dict:
        def apex(a: Apex) -> dict:
            return {"time_s": a.time_s, "height_m": a.height_m, "prominence_m": a.prominence_m,
                    "stderr_s": a.stderr_s, "sample_time_s": a.sample_time_s, "fit_samples": int(len(a.fit_times_s))}

        return {
            "trajectory": self.trajectory_source,
            "jump_scans_registered": self.jump_scans_registered,
            "lidar_frames": int(len(self.lidar_times_s)),
            "lidar_apexes": [apex(a) for a in self.lidar_apexes],
            "performers": {
                n: {"offset_s": p.clock.offset_s, "rate": p.clock.rate, "ppm": p.clock.ppm, "method": p.clock.method,
                    "frames": p.frames, "dropped_frames": p.dropped_frames, "mocap_span_s": list(p.mocap_span_s),
                    "height_point": p.point, "apexes": [apex(a) for a in p.apexes],
                    "pairs": [{"lidar_apex_s": a.time_s, "mocap_s": b.time_s,
                               **({"lidar_s": al.lidar_time_s, "aligned": al.aligned, "rms_m": al.rms_m,
                                   "samples": al.samples} if al else {"lidar_s": a.time_s})}
                              for (a, b), al in zip(p.pairs, p.alignments or [None] * len(p.pairs))],
                    "resampled": f"{n}_at_lidar.npz"}
                for n, p in self.performers.items()},
            "warnings": self.warnings,
        }


def lidar_heights(traj: Trajectory, up) -> np.ndarray:
    u = np.asarray(up, np.float64)
    return traj.positions @ (u / np.linalg.norm(u))


def lidar_mount_m() -> np.ndarray:
    """The LiDAR's position in the head joint's frame from the rig file (+X left, +Y up, +Z forward)."""
    m = json.loads((COMMON_DIR / "config" / "rig.json").read_text())["lidar_mount"]
    return np.array([0.0, m["above_head_joint_m"], m["forward_of_head_joint_m"]])


def performer_height(motion, role: str, config: SyncConfig) -> tuple[np.ndarray, str]:
    """The height whose jumps are matched to the LiDAR's: for the wearer the point where its skeleton carries the
    LiDAR (the LiDAR is on the head, and a head's path in a jump is not the hips'), else the hips (the paper's)."""
    if role == "wearer" and config.wearer_point == "sensor":
        sensor = motion.sensor_position_m(lidar_mount_m())
        if sensor is not None:
            return sensor[:, 1], "sensor"
    return motion.hips_height_m(), "hips"


def aligned_pairs(pairs, alignments: list[JumpAlignment]):
    """The pairs with each LiDAR time replaced by the aligned one (for the clock fit)."""
    return [(replace(a, time_s=al.lidar_time_s), b) for (a, b), al in zip(pairs, alignments)]


def _with_jump_scans(capture: Capture, trajectory: Trajectory, apexes: list[Apex]) -> tuple[Trajectory, int, str]:
    """The trajectory with its poses through the jumps re-registered from the scans, how many were, and a warning
    if some could not be (no scans in the capture folder, no still scan near a jump)."""
    try:
        r = refine_jump_poses(capture.root, trajectory, [a.time_s for a in apexes])
    except HiscError as exc:
        return trajectory, 0, f"the jumps' LiDAR poses are the trajectory's: {exc}"
    if r.jumps_without_reference or r.kept:
        return r.trajectory, r.registered, (f"{r.jumps_without_reference} jump(s) without a still scan nearby and "
                                            f"{r.kept} scan(s) matching too little of it keep the trajectory's poses")
    return r.trajectory, r.registered, ""


def sync_capture(capture: Capture, trajectory: Trajectory, config: SyncConfig = SyncConfig()) -> SyncResult:
    """Clocks of both suits against the LiDAR's. The wearer's from the jumps seen in both the LiDAR height and the
    height of its skeleton's LiDAR point, each matched jump's time refined by aligning the two jump shapes
    (sync/align.py); the second person's from its own jumps when it jumps with the wearer, else through the host
    receive times (device logs), else the wearer's clock is assumed (one Axis Studio session, warned)."""
    if len(trajectory) < 10:
        raise HiscError(f"{trajectory.source}: {len(trajectory)} poses, too few to find the sync jumps")
    warnings: list[str] = []
    heights = lidar_heights(trajectory, config.lidar_up)
    lidar_apexes = find_apexes(trajectory.times_s, heights, config.jumps)
    if not lidar_apexes:
        raise HiscError(f"{trajectory.source}: no sync jump in the LiDAR height (prominence >= "
                        f"{config.jumps.min_prominence_m} m within {config.jumps.window_s} s)")
    registered = 0
    if config.jump_scans:
        trajectory, registered, note = _with_jump_scans(capture, trajectory, lidar_apexes)
        warnings += [note] if note else []
        heights = lidar_heights(trajectory, config.lidar_up)
        lidar_apexes = find_apexes(trajectory.times_s, heights, config.jumps) or lidar_apexes
    out: dict[str, PerformerSync] = {}
    for role in ("wearer", "second"):
        motion = capture.performers.get(role)
        if motion is None:
            continue
        height, point = performer_height(motion, role, config)
        apexes = find_apexes(motion.mocap_time_s, height, config.jumps)
        pairs = match_apexes(lidar_apexes, apexes, config.match_tolerance_s) if apexes else []
        clock, alignments = None, []
        if pairs and role == "wearer" and point == "sensor" and config.align_half_window_s > 0:
            alignments = [align_jump(trajectory.times_s, heights, motion.mocap_time_s, height, a.time_s, b.time_s,
                                     config.align_half_window_s, config.align_search_s) for a, b in pairs]
            warnings += [f"wearer: the jump at LiDAR {al.lidar_time_s:.3f} s had too few samples to align "
                         f"({al.samples}); its apexes' time is used" for al in alignments if not al.aligned]
        if pairs and (role == "wearer" or len(pairs) >= 2):
            clock = fit_clock(aligned_pairs(pairs, alignments) if alignments else pairs)
            if len(pairs) == 1:
                warnings.append(f"{role}: only one sync jump matched; the clock rate is taken as 1")
        elif role == "second" and "wearer" in out:
            wearer = capture.performers["wearer"]
            w = out["wearer"].clock
            if motion.receive_host_ns is not None and wearer.receive_host_ns is not None:
                clock = clock_via_receive_times(w, wearer.mocap_time_s, wearer.receive_host_ns * 1e-9,
                                                motion.mocap_time_s, motion.receive_host_ns * 1e-9)
            else:
                clock = ClockModel(w.offset_s, w.rate, "the wearer's clock (no jump, no receive times)")
                warnings.append("second: no sync jump and no receive times; its BVH is assumed to share the "
                                "wearer's clock (one Axis Studio session)")
        if clock is None:
            raise HiscError(f"{motion.source}: no sync jump of the {role} matches one of the LiDAR's "
                            f"(LiDAR apexes at {', '.join(f'{a.time_s:.2f}' for a in lidar_apexes)} s)")
        out[role] = PerformerSync(role, clock, apexes, pairs, motion.frames, motion.dropped_frames(),
                                  (float(motion.mocap_time_s[0]), float(motion.mocap_time_s[-1])), point, height,
                                  alignments)
    if "wearer" not in out:
        raise HiscError(f"{capture.root}: no wearer's motion to synchronise")
    return SyncResult(lidar_apexes, trajectory.times_s, heights, out, trajectory.source, warnings, registered)


def write_sync(result: SyncResult, capture: Capture, out_dir: Path, config: SyncConfig = SyncConfig()) -> Path:
    """sync.json and, per performer, <role>_at_lidar.npz: the BVH channels at the LiDAR frame times."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for role, ps in result.performers.items():
        motion = capture.performers[role]
        r = resample(motion, ps.clock, result.lidar_times_s, config.max_gap_s)
        np.savez(out_dir / f"{role}_at_lidar.npz", lidar_time_s=r.lidar_time_s, mocap_time_s=r.mocap_time_s,
                 gap_s=r.gap_s, valid=r.valid, channels=r.bvh.motion,
                 joint_names=np.array(r.bvh.names), joint_parents=r.bvh.parents,
                 joint_offsets=r.bvh.offsets,
                 joint_channels=np.array([" ".join(j.channels) for j in r.bvh.joints]))
    path = out_dir / SYNC_FILE
    doc = result.to_json()
    doc["capture"], doc["capture_kind"] = str(capture.root), capture.kind
    path.write_text(json.dumps(doc, indent=1))
    return path


def read_sync(out_dir: Path) -> dict:
    path = Path(out_dir) / SYNC_FILE
    if not path.is_file():
        raise file_error(path, "no sync result (run `hisc4d sync CAPTURE -o OUT` first)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise file_error(path, f"not readable JSON ({exc})") from None


def clock_of(doc: dict, role: str) -> ClockModel:
    p = doc["performers"][role]
    return ClockModel(p["offset_s"], p["rate"], p.get("method", ""))
