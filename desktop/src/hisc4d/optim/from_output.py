"""The optimizer fed from a refiner output folder: both people's Baseline 2 as the initial motion, the wearer's
LiDAR poses, the second person's cropped points and the scene mesh, all in W; the result saved as `ours`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d

from hisc4d.errors import file_error
from hisc4d.metrics.results import PERSONS_DIR, PersonResult, load_person, load_points
from hisc4d.optim.driver import PersonInput, SceneInput

CHECKPOINTS_DIR = "optim"
SCENE_FILE = "scene_mesh.ply"


def read_scene(out_dir: Path) -> SceneInput:
    path = Path(out_dir) / SCENE_FILE
    if not path.is_file():
        raise file_error(path, "no scene mesh in W (the map stage of `hisc4d refine` writes it)")
    mesh = o3d.io.read_triangle_mesh(str(path))
    if len(mesh.triangles) == 0:
        raise file_error(path, "no triangles in the scene mesh")
    return SceneInput.from_open3d(mesh)


def span(valid: np.ndarray) -> slice:
    """First to last valid frame: the optimizer needs a contiguous motion."""
    f = np.flatnonzero(valid)
    return slice(int(f[0]), int(f[-1]) + 1)


def person_inputs(out_dir: Path, world_T_lidar: np.ndarray) -> tuple[list[PersonInput], dict[str, PersonResult],
                                                                      dict[str, slice]]:
    """world_T_lidar (F, 4, 4): the wearer's LiDAR in W at the LiDAR frame times."""
    out_dir = Path(out_dir)
    people, initial, spans = [], {}, {}
    loc = json.loads((out_dir / "localize.json").read_text()) if (out_dir / "localize.json").is_file() else {}
    calib = json.loads((out_dir / "calib.json").read_text()) if (out_dir / "calib.json").is_file() else {}
    track = json.loads((out_dir / "track.json").read_text()) if (out_dir / "track.json").is_file() else {}
    for role in ("wearer", "second"):
        path = out_dir / PERSONS_DIR / role / "baseline2.npz"
        if not path.is_file():
            continue
        r = load_person(path)
        s = span(r.valid)
        initial[role], spans[role] = r, s
        p = PersonInput(role, r.poses[s].copy(), r.trans[s].copy(), r.betas, imu_body_pose=r.poses[s, 3:].copy())
        if role == "wearer":
            p.lidar_T = world_T_lidar[s]
            if "head_to_lidar_m" in loc:
                p.head_to_lidar = np.asarray(loc["head_to_lidar_m"], float)
        else:
            pts = load_points(out_dir, role)
            if pts is not None:
                starts = np.concatenate([[0], np.cumsum(pts.counts)])
                frames = range(len(pts.counts))[s]
                p.points = [pts.points[starts[i]:starts[i + 1]] @ pts.world_T_lidar[i, :3, :3].T
                            + pts.world_T_lidar[i, :3, 3] for i in frames]
                p.viewer_T = pts.world_T_lidar[s]
                if "beam_altitudes_deg" in calib:
                    p.viewer_beams_deg = np.asarray(calib["beam_altitudes_deg"], float)
                if "static_tolerance_m" in track.get("config", {}):
                    p.points_scene_margin_m = float(track["config"]["static_tolerance_m"])
        people.append(p)
    if not people:
        raise file_error(out_dir / PERSONS_DIR, "no baseline2.npz of either person (localisation and tracking)")
    return people, initial, spans


def save_ours(out_dir: Path, initial: dict[str, PersonResult], spans: dict[str, slice], results,
              method: str = "ours") -> list[Path]:
    paths = []
    for role, r in initial.items():
        poses, trans = r.poses.copy(), r.trans.copy()
        s = spans[role]
        poses[s], trans[s] = results[role].pose, results[role].trans
        valid = np.zeros_like(r.valid)
        valid[s] = True
        paths.append(PersonResult(role, method, r.lidar_time_s, poses, trans, r.betas, valid & r.valid).save(out_dir))
    return paths
