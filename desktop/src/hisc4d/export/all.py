"""Everything OUT holds, exported into OUT/export."""

from __future__ import annotations

import shutil
from pathlib import Path

from hisc4d.body.layer import BodyModel
from hisc4d.errors import file_error
from hisc4d.export.formats import write_amass, write_pelvis_tum, write_points, write_sloper4d
from hisc4d.capture.trajectory import read_tum
from hisc4d.metrics.results import load_points, person_results

EXPORT_DIR = "export"


def export_all(out_dir: Path, body: BodyModel | None = None, dest: Path | None = None) -> list[Path]:
    out_dir = Path(out_dir)
    dest = Path(dest) if dest is not None else out_dir / EXPORT_DIR
    results = {}
    for r in person_results(out_dir):
        results.setdefault(r.role, {})[r.method] = r
    if not results:
        raise file_error(out_dir / "persons", "no results to export")
    traj_path = out_dir / "lidar_trajectory.tum"
    if not traj_path.is_file():
        raise file_error(traj_path, "no LiDAR trajectory in W (the map stage of `hisc4d refine` writes it)")
    dest.mkdir(parents=True, exist_ok=True)
    body = body or BodyModel.load()
    traj = read_tum(traj_path)
    points = load_points(out_dir, "second")
    paths = [write_sloper4d(dest / "sloper4d.pkl", results, traj, points)]
    for role, methods in results.items():
        best = methods.get("ours") or methods.get("baseline2") or next(iter(methods.values()))
        paths.append(write_amass(dest / f"{role}_{best.method}_amass.npz", body, best))
        paths.append(write_pelvis_tum(dest / f"{role}_{best.method}_pelvis.tum", body, best))
    if points is not None:
        paths.append(write_points(dest / "second_points.npz", points))
    shutil.copyfile(traj_path, dest / "lidar_trajectory.tum")
    paths.append(dest / "lidar_trajectory.tum")
    scene = out_dir / "scene_mesh.ply"
    if scene.is_file():
        shutil.copyfile(scene, dest / "scene_mesh.ply")
        paths.append(dest / "scene_mesh.ply")
    return paths
