"""Every metric the results in an output folder allow: the paper's (CD_foot, FSE, ACC, GLE, L_coll, CD_v2p) for
each person and method, and with a simulated capture's ground truth the sync error, ATE, MPJPE, per-vertex error
and the map's distance to the true scene."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from hisc4d.body.layer import BodyModel
from hisc4d.errors import file_error
from hisc4d.metrics.motion import acc, cd_foot, fse, gle
from hisc4d.metrics.results import PersonResult, load_points, person_results
from hisc4d.metrics.scene import cd_v2p, l_coll, map_to_scene_distance, mesh_distance, visible_vertices
from hisc4d.metrics.truth import align_rigid, ate, mpjpe, per_vertex_error, sync_error
from hisc4d.sync.clock import ClockModel
from hisc4d.sync.resample import slerp

CHUNK = 256  # frames posed at once
SCENE_MESH_FILES = ("scene_mesh.ply", "map/scene_mesh.ply")
MAP_FILES = ("map.ply", "map/map.ply")
TRAJECTORY_FILE = "lidar_trajectory.tum"


def _first(out: Path, names) -> Path | None:
    return next((out / n for n in names if (out / n).is_file()), None)


def _read_mesh(path: Path):
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(path))
    if len(m.triangles) == 0:
        raise file_error(path, "no triangles in the mesh")
    return np.asarray(m.vertices), np.asarray(m.triangles)


def _pose(body: BodyModel, poses: np.ndarray, betas: np.ndarray, trans: np.ndarray):
    with torch.no_grad():
        o = body(torch.as_tensor(poses, dtype=body.dtype), torch.as_tensor(betas, dtype=body.dtype),
                 torch.as_tensor(trans, dtype=body.dtype))
    return o.vertices.numpy().astype(np.float64), o.joints.numpy().astype(np.float64)


class _Sim:
    """A simulated capture's ground truth, read only here: SMPL of both people, the LiDAR poses, the clocks."""

    def __init__(self, capture: Path):
        path = capture / "gt.npz"
        if not path.is_file():
            raise file_error(path, "no ground truth (gt.npz of a simulated capture)")
        self.gt = np.load(path)
        self.capture = capture
        self.t0 = float(self.gt["sensor_clock_start_ns"]) * 1e-9
        self.times = self.gt["times_s"] + self.t0  # sensor clock

    def clock(self, role: str, kind: str) -> ClockModel:
        off, rate = self.gt[f"{role}_mocap_clock"]
        if kind == "pcap":  # BVH row times: the suit's first frame counted as 0 (how the simulator exports)
            off = off + rate * np.ceil(-off / rate * 100.0) / 100.0
        return ClockModel(self.t0 + off, rate)

    def smpl_at(self, role: str, lidar_times: np.ndarray):
        t = np.clip(lidar_times, self.times[0], self.times[-1])
        i1 = np.clip(np.searchsorted(self.times, t), 1, len(self.times) - 1)
        i0 = i1 - 1
        w = (t - self.times[i0]) / (self.times[i1] - self.times[i0])
        q = Rotation.from_rotvec(self.gt[f"{role}_poses"].reshape(-1, 3)).as_quat().reshape(-1, 24, 4)
        qs = slerp(q[i0], q[i1], np.repeat(w[:, None], 24, 1))
        poses = Rotation.from_quat(qs.reshape(-1, 4)).as_rotvec().reshape(-1, 72)
        tr = self.gt[f"{role}_trans"]
        trans = (1 - w)[:, None] * tr[i0] + w[:, None] * tr[i1]
        return poses, trans, self.gt[f"{role}_betas"]

    def lidar_positions(self, times: np.ndarray) -> np.ndarray:
        tf = self.gt["frame_column_times_s"][:, -1] + self.t0
        p = self.gt["frame_world_T_lidar"][:, :3, 3]
        return np.column_stack([np.interp(times, tf, p[:, k]) for k in range(3)])

    def scene_mesh(self):
        return _read_mesh(self.capture / "scene.ply")


def _person_metrics(body: BodyModel, r: PersonResult, scene, points, grid, truth, sim_to_w) -> dict:
    """grid: (beam altitudes in degrees, columns) of the LiDAR, for the visible vertices of CD_v2p."""
    reg = body.regions
    left = np.concatenate([reg.heel["left"], reg.toe["left"]])
    right = np.concatenate([reg.heel["right"], reg.toe["right"]])
    feet = np.concatenate([left, right])
    keep = np.flatnonzero(r.valid)
    times = r.lidar_time_s[keep]
    foot_v, pelvis, coll, v2p, err_j, err_v = [], [], [], [], [], []
    for s in range(0, len(keep), CHUNK):
        idx = keep[s:s + CHUNK]
        v, j = _pose(body, r.poses[idx], r.betas, r.trans[idx])
        foot_v.append(v[:, feet])
        pelvis.append(j[:, 0])
        if scene is not None:
            coll.append(l_coll(v, *scene) * len(idx))
        if points is not None:
            for k, i in enumerate(idx):
                f = int(np.argmin(np.abs(points.lidar_time_s - r.lidar_time_s[i])))
                if abs(points.lidar_time_s[f] - r.lidar_time_s[i]) > 1e-3 or points.counts[f] == 0:
                    continue
                lidar_T_w = np.linalg.inv(points.world_T_lidar[f])
                local = v[k] @ lidar_T_w[:3, :3].T + lidar_T_w[:3, 3]
                vis = visible_vertices(local, *grid)
                if len(vis):  # a body out of the beams' view has no CD_v2p in that frame
                    v2p.append(cd_v2p(local[vis], points.frame(f)))
        if truth is not None:
            gp, gtr, gb = truth.smpl_at(r.role, r.lidar_time_s[idx])
            gv, gj = _pose(body, gp, gb, gtr)
            rot, tr = sim_to_w[:3, :3], sim_to_w[:3, 3]
            err_j.append(mpjpe(j, gj @ rot.T + tr) * len(idx))
            err_v.append(per_vertex_error(v, gv @ rot.T + tr) * len(idx))
    fv = np.concatenate(foot_v)
    nl = len(left)
    local_left, local_right = np.arange(nl), np.arange(nl, len(feet))
    dt = float(np.median(np.diff(times))) if len(times) > 1 else float("nan")
    out = {"frames": int(len(keep)),
           "fse_m": fse(fv, local_left, local_right),
           "acc_mps2": acc(np.concatenate(pelvis), dt)}
    if scene is not None:
        out["cd_foot_m"] = cd_foot(fv, local_left, local_right, mesh_distance(*scene))
        out["l_coll_m"] = float(np.sum(coll) / len(keep))
    if r.role == "wearer":
        out["gle_m"] = gle(fv, np.arange(len(feet)))
    if v2p:
        out["cd_v2p_m"] = float(np.mean(v2p))
    if truth is not None:
        out["mpjpe_m"] = float(np.sum(err_j) / len(keep))  # chunk means weighted by their frames
        out["per_vertex_m"] = float(np.sum(err_v) / len(keep))
    return out


def evaluate(out_dir: Path, gt_capture: Path | None = None, model: Path | None = None,
             progress: bool = False, ablation: bool = False) -> dict:
    """Every metric OUT's results allow; with `ablation`, report["ablation"][role][name] for the loss-group
    ablation's runs (hisc4d.optim.ablation) too."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise file_error(out_dir, "no such output folder")
    report: dict = {"output": str(out_dir)}
    truth = _Sim(Path(gt_capture)) if gt_capture is not None else None
    sync = json.loads((out_dir / "sync.json").read_text()) if (out_dir / "sync.json").is_file() else None
    calib = json.loads((out_dir / "calib.json").read_text()) if (out_dir / "calib.json").is_file() else None
    if truth is not None and sync is not None:
        report["sync_error_s"] = {}
        for role, p in sync["performers"].items():
            est = ClockModel(p["offset_s"], p["rate"])
            report["sync_error_s"][role] = sync_error(est, truth.clock(role, sync.get("capture_kind", "device")),
                                                      np.array(p["mocap_span_s"]))
    sim_to_w = None
    if truth is not None and calib is not None:
        w_T_l0 = np.array(calib["world_T_lidar0"])
        sim_T_l0 = truth.gt["frame_world_T_lidar"][0]
        sim_to_w = w_T_l0 @ np.linalg.inv(sim_T_l0)
        up_true = sim_T_l0[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        g = np.array(calib["ground"]["normal"])
        report["calib"] = {"gravity_error_deg": float(np.degrees(np.arccos(np.clip(g @ up_true, -1, 1))))}
    traj_path = out_dir / TRAJECTORY_FILE
    align = None
    if traj_path.is_file() and truth is not None:
        from hisc4d.capture.trajectory import read_tum

        tr = read_tum(traj_path)
        q = truth.lidar_positions(tr.times_s)
        report["ate_m"] = ate(tr.positions, q)
        align = align_rigid(tr.positions, q)
    map_path = _first(out_dir, MAP_FILES)
    if map_path is not None and truth is not None and align is not None:
        import open3d as o3d

        pts = np.asarray(o3d.io.read_point_cloud(str(map_path)).points)
        report["map_to_scene_m"] = map_to_scene_distance(pts @ align[0].T + align[1], *truth.scene_mesh())
    scene_path = _first(out_dir, SCENE_MESH_FILES)
    scene = _read_mesh(scene_path) if scene_path is not None else None
    if scene is None and truth is not None and sim_to_w is not None:
        v, f = truth.scene_mesh()  # the true scene, in W, when the refiner has no mesh yet
        scene = (v @ sim_to_w[:3, :3].T + sim_to_w[:3, 3], f)
        report["scene"] = "the true scene (gt)"
    elif scene_path is not None:
        report["scene"] = str(scene_path)
    groups = {"persons": person_results(out_dir)}
    if ablation:
        from hisc4d.optim.ablation import ABLATION_DIR

        groups["ablation"] = person_results(out_dir / ABLATION_DIR)
    if any(groups.values()):
        body = BodyModel.load(model, dtype=torch.float64)
        todo = [(key, r) for key, results in groups.items() for r in results]
        for key, r in tqdm(todo, desc="evaluating", disable=not progress, leave=False):
            points = load_points(out_dir, r.role) if r.role == "second" and calib is not None else None
            grid = (np.array(calib["beam_altitudes_deg"]), int(calib["columns"])) if points is not None else None
            report.setdefault(key, {}).setdefault(r.role, {})[r.method] = _person_metrics(
                body, r, scene, points, grid, truth if sim_to_w is not None else None, sim_to_w)
    return report
