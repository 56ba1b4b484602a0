"""The whole optimization: every person, window after window, with a checkpoint per finished window.

Input is plain arrays (`PersonInput`, `SceneInput`), so that the refiner's CLI and the benchmarks call the same
function. Windows of `config.window` frames overlap by `config.fixed_boundary_frames`: those leading frames keep
the previous window's result, and the correction found at the last of them is carried onto the initial motion of
the rest of the window. Each window depends only on the inputs, the config and the previous window, so a run
resumed from its checkpoints ends exactly as an uninterrupted one.
"""

from __future__ import annotations

import hashlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from hisc4d.body.layer import BodyModel
from hisc4d.errors import HiscError
from hisc4d.optim.config import OptimConfig, load_config
from hisc4d.optim.kinematics import HEAD, BodyKinematics
from hisc4d.optim.lidar_view import pack
from hisc4d.optim.scene_field import SceneField
from hisc4d.optim.stages import WindowInput, WindowProblem
from hisc4d.optim.subsets import LossVertices

BODY_REACH_M = np.array([1.1, 1.1, 1.2])  # how far from the pelvis a body's vertices can be (world, Z up)


@dataclass
class PersonInput:
    name: str
    pose: np.ndarray                        # (T, 72) initial SMPL pose, world placement folded into pose[:3]
    trans: np.ndarray                       # (T, 3)
    betas: np.ndarray                       # (S,)
    imu_body_pose: np.ndarray | None = None  # (T, 69) the suit's joint rotations; default pose[:, 3:]
    lidar_T: np.ndarray | None = None       # (T, 4, 4) world_T_lidar of the LiDAR this person wears
    head_to_lidar: np.ndarray | None = None  # (3,) the LiDAR's position in the head joint's frame; None: from frame 0
    points: list[np.ndarray] | None = None   # per frame (n_i, 3) world points on this person
    viewer_T: np.ndarray | None = None       # (T, 4, 4) the LiDAR that took `points`
    viewer_beams_deg: np.ndarray | None = None  # (R,) its beams' altitudes: the vertices it sees by HPR (else z-buffer)
    points_scene_margin_m: float | None = None  # `points` hold no return this near the scene (the crop's static test)

    def check(self) -> None:
        t = len(self.pose)
        if self.pose.shape != (t, 72) or self.trans.shape != (t, 3):
            raise HiscError(f"{self.name}: pose must be (T, 72) and trans (T, 3), got {self.pose.shape}, "
                            f"{self.trans.shape}")
        for key in ("lidar_T", "viewer_T"):
            a = getattr(self, key)
            if a is not None and a.shape != (t, 4, 4):
                raise HiscError(f"{self.name}: {key} must be ({t}, 4, 4), got {a.shape}")
        if self.points is not None:
            if len(self.points) != t:
                raise HiscError(f"{self.name}: {len(self.points)} point frames for {t} frames")
            if self.viewer_T is None:
                raise HiscError(f"{self.name}: points given without viewer_T (the LiDAR poses that saw them)")


@dataclass
class SceneInput:
    vertices: np.ndarray  # (V, 3) world, m
    faces: np.ndarray     # (F, 3)

    @classmethod
    def from_open3d(cls, mesh) -> "SceneInput":
        return cls(np.asarray(mesh.vertices), np.asarray(mesh.triangles))


@dataclass
class PersonResult:
    pose: np.ndarray   # (T, 72)
    trans: np.ndarray  # (T, 3)
    losses: list[list[dict[str, float]]]  # per window, per stage: the weighted terms at the stage's end


def windows(n_frames: int, size: int, overlap: int) -> list[tuple[int, int]]:
    """[start, end) of each window; each after the first begins `overlap` frames before the previous end."""
    spans, start = [], 0
    while True:
        end = min(start + size, n_frames)
        spans.append((start, end))
        if end == n_frames:
            return spans
        start = end - overlap


def default_device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def build_scene_field(scene: SceneInput, people: list[PersonInput], config: OptimConfig,
                      device: torch.device) -> SceneField:
    """The distance field over where the people's bodies can be (initial pelvis +- reach + margin)."""
    pelvis = np.concatenate([p.trans for p in people])
    reach = BODY_REACH_M + config.field_margin_m
    lo, hi = pelvis.min(0) - reach, pelvis.max(0) + reach
    steps = np.stack(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3, indexing="ij"), -1).reshape(-1, 3) * reach
    occupied = (pelvis[::5, None] + steps[None]).reshape(-1, 3)
    return SceneField.build(scene.vertices, scene.faces, lo, hi, occupied, voxel=config.field_voxel_m,
                            block=config.field_block, device=device)


def _fingerprint(person: PersonInput, config: OptimConfig, index: int) -> str:
    h = hashlib.sha256(config.fingerprint().encode())
    for a in (person.pose, person.trans, person.betas, person.viewer_beams_deg):
        if a is not None:
            h.update(np.ascontiguousarray(a, np.float64).tobytes())
    h.update(f"{person.name}/{index}/{person.points_scene_margin_m}".encode())
    return h.hexdigest()[:20]


def lidar_to_head(kin: BodyKinematics, person: PersonInput, device) -> np.ndarray:
    """t_hl = R_H^T (J_head - T_lidar): from the mount if known, else from the first frame (paper Eq. 5)."""
    if person.head_to_lidar is not None:
        return -np.asarray(person.head_to_lidar, float)
    with torch.no_grad():
        pose = torch.as_tensor(person.pose[:1], dtype=kin.v_shaped.dtype, device=device)
        local = kin.local_pose(pose[:, 3:])
        rot = torch.as_tensor(Rotation.from_rotvec(person.pose[0, :3]).as_matrix(), dtype=pose.dtype, device=device)
        head = rot @ (local.joints[0, HEAD] - kin.pelvis) + kin.pelvis + torch.as_tensor(person.trans[0], device=device,
                                                                                       dtype=pose.dtype)
        head_rot = rot @ local.rotations[0, HEAD]
    return (head_rot.T @ (head - torch.as_tensor(person.lidar_T[0, :3, 3], dtype=pose.dtype, device=device))).cpu().numpy()


def optimize(people: list[PersonInput], scene: SceneInput, config: OptimConfig | None = None,
             out_dir: str | Path | None = None, body: BodyModel | None = None, device: str | torch.device | None = None,
             progress: bool = True, field: SceneField | None = None,
             people_at_once: int = 2) -> dict[str, PersonResult]:
    """Refine every person's motion; with out_dir, each finished window is saved there and a rerun resumes.
    `field`: a scene distance field already built for these people (`build_scene_field`). `people_at_once`: people
    optimized side by side in threads (they share nothing but the field; torch and the k-d tree release the GIL, so
    two people keep two cores busy even with one torch thread each)."""
    config = config or load_config()
    body = body or BodyModel.load()
    device = torch.device(device) if device is not None else default_device()
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    for p in people:
        p.check()
    field = field if field is not None else build_scene_field(scene, people, config, device)
    with ThreadPoolExecutor(max_workers=max(1, min(people_at_once, len(people)))) as pool:
        running = [pool.submit(_optimize_person, person, i, field, config, body, device, out, progress)
                   for i, person in enumerate(people)]
        return {person.name: job.result() for person, job in zip(people, running)}


def _as(a, device, dtype=torch.float32):
    return None if a is None else torch.as_tensor(np.asarray(a), dtype=dtype, device=device)


def _optimize_person(person: PersonInput, person_index: int, field: SceneField, config: OptimConfig,
                     body: BodyModel, device, out: Path | None, progress: bool) -> PersonResult:
    n = len(person.pose)
    kin = BodyKinematics.of(body, person.betas, device)
    lv = LossVertices.choose(kin.v_shaped.cpu().numpy(), body.regions, config.collision_voxel_m,
                             config.penetration_voxel_m, config.foot_toe_stride, device)
    rotation_in = Rotation.from_rotvec(person.pose[:, :3]).as_matrix()
    imu_body = person.imu_body_pose if person.imu_body_pose is not None else person.pose[:, 3:]
    t_hl = lidar_to_head(kin, person, device) if person.lidar_T is not None else None
    trans_out, rot_out, body_out = person.trans.copy(), rotation_in.copy(), person.pose[:, 3:].copy()
    losses = []
    spans = windows(n, config.window, config.fixed_boundary_frames)
    for w, (start, end) in enumerate(tqdm(spans, desc=f"optimize {person.name}", disable=not progress,
                                          position=person_index)):
        path = out / f"{person.name}_window{w:04d}.npz" if out is not None else None
        key = _fingerprint(person, config, w)
        if path is not None and path.exists():
            saved = np.load(path, allow_pickle=False)
            if str(saved["fingerprint"]) == key:
                trans_out[start:end], rot_out[start:end], body_out[start:end] = (saved["trans"], saved["rotation"],
                                                                                   saved["body_pose"])
                losses.append([{k: float(v) for k, v in zip(saved["loss_names"][s], saved["loss_values"][s])
                                if np.isfinite(v)} for s in range(3)])
                continue
        fixed = config.fixed_boundary_frames if w > 0 else 0
        trans, rot, bpose = person.trans[start:end].copy(), rotation_in[start:end].copy(), person.pose[start:end, 3:].copy()
        if fixed:
            last = start + fixed - 1
            # carry the correction found at the seam onto the initial motion after it
            trans[fixed:] += trans_out[last] - person.trans[last]
            rot[fixed:] = (rot_out[last] @ rotation_in[last].T) @ rot[fixed:]
            trans[:fixed], rot[:fixed], bpose[:fixed] = (trans_out[start:start + fixed], rot_out[start:start + fixed],
                                                         body_out[start:start + fixed])
        torch.manual_seed(config.seed)
        rng = np.random.default_rng([config.seed, person_index, w])
        data = WindowInput(_as(trans, device), _as(rot, device), _as(bpose, device), _as(imu_body[start:end], device),
                           fixed, lidar_position=None if person.lidar_T is None else _as(person.lidar_T[start:end, :3, 3],
                                                                                          device),
                           lidar_to_head=_as(t_hl, device))
        if person.points is not None:
            pts, mask = pack([np.asarray(p, np.float32).reshape(-1, 3) for p in person.points[start:end]],
                             config.max_points_per_frame, rng, width=3)
            data.points, data.points_mask = _as(pts, device), torch.as_tensor(mask, device=device)
            data.viewer_T = person.viewer_T[start:end]
            data.viewer_beams_deg = person.viewer_beams_deg
            data.points_scene_margin_m = person.points_scene_margin_m
        result = WindowProblem(kin, lv, field, config, data, rng).run()
        trans_out[start:end], rot_out[start:end], body_out[start:end] = result.trans, result.rotation, result.body_pose
        losses.append(result.losses)
        if path is not None:
            names = sorted({k for s in result.losses for k in s})
            np.savez(path.with_suffix(".tmp.npz"), fingerprint=key, trans=result.trans, rotation=result.rotation,
                     body_pose=result.body_pose, loss_names=np.array([names] * 3),
                     loss_values=np.array([[s.get(k, np.nan) for k in names] for s in result.losses]))
            path.with_suffix(".tmp.npz").replace(path)
    pose = np.concatenate([Rotation.from_matrix(rot_out).as_rotvec(), body_out], 1)
    return PersonResult(pose, trans_out, losses)
