"""The scene map and mesh of a `hisc4d map` folder against a simulated capture's truth, for what the map holds that
is not the scene (people who stood still) and what of the scene it keeps (tests and benchmarks only: a method
never reads gt.npz or scene.ply).

`python -m hisc4d.slam.map_evaluation CAPTURE OUT [--without]` prints one JSON line of figures for OUT's map.ply and
scene_mesh.ply (placed on the truth by the trajectory's best rigid alignment); with --without also for the map and
mesh of OUT's keyframes and poses without the free-space test (the map stage before it).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from hisc4d.slam.evaluation import ground_truth_trajectory, trajectory_errors
from hisc4d.slam.keyframes import level_frame, voxel_mean
from hisc4d.slam.trajectory import read_tum, transform_points

OFF_M = 0.05          # a point farther than this from the true scene is off it
PEOPLE_XY_M = 0.4     # ... and where people stood when within this of a pelvis's path (on XY)


def _distance(scene: o3d.t.geometry.RaycastingScene, points: np.ndarray) -> np.ndarray:
    return scene.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


def _raycasting(mesh: o3d.geometry.TriangleMesh) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene


def still_body(gt: dict, role: str = "second", every_s: float = 0.5, min_z_m: float = 0.15) -> np.ndarray:
    """The true body's vertices (above `min_z_m`: not the soles) of `role` while it stood still (pelvis slower than
    5 cm/s), every `every_s`."""
    import torch

    from hisc4d.body.layer import BodyModel

    trans = gt[f"{role}_trans"]
    rate = float(gt["rate_hz"])
    speed = np.r_[0.0, np.linalg.norm(np.diff(trans[:, :2], axis=0), axis=1)] * rate
    still = np.flatnonzero(speed < 0.05)[::max(1, int(round(every_s * rate)))]
    if len(still) == 0:
        return np.zeros((0, 3))
    with torch.no_grad():
        v = BodyModel.load()(torch.tensor(gt[f"{role}_poses"][still]), torch.tensor(gt[f"{role}_betas"]),
                             torch.tensor(trans[still])).vertices.numpy().reshape(-1, 3)
    return v[v[:, 2] > min_z_m]


def map_figures(capture: str | Path, out: str | Path, map_points: np.ndarray | None = None,
                mesh: o3d.geometry.TriangleMesh | None = None) -> dict:
    """Figures of a map and mesh (OUT's own unless given, in OUT's world; the mesh's only when there is one)."""
    from hisc4d.slam.pipeline import load_keyframes

    capture, out = Path(capture), Path(out)
    truth = ground_truth_trajectory(capture / "gt.npz")
    errors = trajectory_errors(read_tum(out / "traj_slam.txt"), truth)
    align = errors.gt_T_est
    if map_points is None:
        map_points = np.asarray(o3d.io.read_point_cloud(str(out / "map.ply")).points)
    if mesh is None and (out / "scene_mesh.ply").is_file():
        mesh = o3d.io.read_triangle_mesh(str(out / "scene_mesh.ply"))
    points = transform_points(align, map_points)
    scene = _raycasting(o3d.io.read_triangle_mesh(str(capture / "scene.ply")))
    d_map = _distance(scene, points)
    gt = dict(np.load(capture / "gt.npz"))
    paths = [cKDTree(gt[f"{role}_trans"][::25, :2]) for role in ("second", "wearer")]

    def where_people_stood(p):
        return np.minimum(*[t.query(p[:, :2])[0] for t in paths]) < PEOPLE_XY_M

    # the scanned scene: the keyframes' returns placed by the true poses, moved onto the scene, people left out
    keys = load_keyframes(out)
    seen = voxel_mean(np.vstack([transform_points(level_frame(g), c.points.astype(np.float64))
                                 for g, c in zip(truth.at(keys.times), keys.clouds)]), 0.05)[0]
    closest = scene.compute_closest_points(o3d.core.Tensor(seen.astype(np.float32)))["points"].numpy()
    reference = voxel_mean(closest[np.linalg.norm(closest - seen, axis=1) < 0.1].astype(np.float64), 0.05)[0]
    figures = {"ate_mm": round(1000 * errors.ate_rmse_m, 2), "map_points": len(points),
               "map_to_scene_mm": round(1000 * float(d_map.mean()), 2), "map_off_scene": int((d_map > OFF_M).sum()),
               "map_off_scene_where_people_stood": int(((d_map > OFF_M) & where_people_stood(points)).sum()),
               "scene_covered_5cm": round(float((cKDTree(points).query(reference)[0] < OFF_M).mean()), 5)}
    if mesh is None:
        return figures
    verts = transform_points(align, np.asarray(mesh.vertices))
    d_mesh = _distance(scene, verts)
    body = still_body(gt)
    placed_mesh = o3d.geometry.TriangleMesh(mesh).transform(align)
    d_body = _distance(_raycasting(placed_mesh), body) if len(body) else np.zeros(0)
    figures.update({"mesh_vertices": len(verts), "mesh_to_scene_mm": round(1000 * float(d_mesh.mean()), 2),
                    "mesh_off_scene": int((d_mesh > OFF_M).sum()), "mesh_over_10cm": int((d_mesh > 0.1).sum()),
                    "mesh_off_scene_where_people_stood": int(((d_mesh > OFF_M) & where_people_stood(verts)).sum()),
                    "still_second_body_within_5cm_of_mesh": round(float((d_body < OFF_M).mean()), 5)
                    if len(d_body) else None})
    return figures


def without_free_space(out: str | Path, mesh: bool = True) -> tuple[np.ndarray, o3d.geometry.TriangleMesh | None]:
    """The map (and mesh) of OUT's keyframes and optimised poses as the map stage made them before the free-space
    test."""
    from hisc4d.slam.mapping import build_map, scene_mesh
    from hisc4d.slam.pipeline import load_keyframes

    keys = load_keyframes(Path(out))
    m = build_map(keys.clouds, keys.optimised)
    return m.points, scene_mesh(m) if mesh else None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hisc4d.slam.map_evaluation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("capture", type=Path, help="the simulated capture (gt.npz, scene.ply)")
    parser.add_argument("out", type=Path, help="the output folder of hisc4d map")
    parser.add_argument("--without", action="store_true", help="also the map without the free-space test")
    args = parser.parse_args(argv)
    rows = {"map": map_figures(args.capture, args.out)}
    if args.without:
        rows["without_free_space"] = map_figures(args.capture, args.out, *without_free_space(args.out))
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
