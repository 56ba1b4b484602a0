"""The global map and the scene mesh.

Map: every keyframe's deskewed cloud placed by its optimised level frame, one averaged point per voxel; a voxel
seen from fewer than `min_keyframes` keyframes is dropped (people walking through leave such one-off traces), and
so is one that other keyframes saw through (`hisc4d.slam.free_space`: their return on the same beam lies well
beyond it, so it was empty then): a person who stood still while several keyframes saw them, whom the mesh would
otherwise hold where they stood (and the optimizer's L_coll push out of their own ghost).
Normals are estimated on the map thinned to the mesh's voxel (the surface's scale; a quarter of the points, and
most of the map's cost) and every map point takes its thinned voxel's; they point towards the sensors that saw
each voxel (the average view direction), so the Poisson surface (Open3D) has its outside where the sensor was;
its low-density and far-from-map parts are trimmed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.slam.free_space import SeenThrough, to_frame
from hisc4d.slam.keyframes import KeyframeCloud, group, level_frame, voxel_keys
from hisc4d.slam.trajectory import invert, transform_points


@dataclass(frozen=True)
class MapParams:
    voxel_m: float = 0.05
    min_keyframes: int = 2
    normal_radius_m: float = 0.3      # on the map thinned to mesh_voxel_m
    poisson_depth: int = 9
    mesh_voxel_m: float = 0.1         # the map is thinned to this for the surface fit
    density_quantile: float = 0.02
    max_mesh_distance_m: float = 0.1  # mesh vertices farther than this from every map point are cut
    seen_through_keyframes: int = 2   # a voxel this many keyframes saw through is dropped (0: none is)
    free_space_voxel_m: float = 0.1   # judged on the map thinned to this (each 5 cm voxel as its 10 cm one)
    free_space_reach_m: float = 10.0  # judged within this of a keyframe (grazing surfaces farther: see SeenThrough)
    free_space_window: int = 2        # seen through in the 5 x 5 pixels around (edges, thin and edge-on surfaces)


@dataclass
class GlobalMap:
    points: np.ndarray   # (N, 3)
    normals: np.ndarray  # (N, 3) unit, towards the observing sensors
    seen_by: np.ndarray  # (N,) keyframes that saw each voxel
    seen_through: int = 0  # voxels dropped as seen through


@dataclass(frozen=True)
class KeyframeBeams:
    """Where each keyframe's beams leave from, in its level frame (`level_T_lidar`, (K, 4, 4): the sensor's roll
    and pitch, and the beams' origin, the lidar frame, above the sensor frame's), their elevations (ascending) and
    the columns."""
    level_T_lidar: np.ndarray
    altitudes_rad: np.ndarray
    columns: int


def keyframe_beams(info: SensorInfo, sensor_poses: np.ndarray) -> KeyframeBeams:
    """The beams of keyframes whose level frames were made from `sensor_poses` (K, 4, 4), the (levelled)
    trajectory's world_T_sensor at their times (`hisc4d.slam.keyframes.level_frame`)."""
    sensor_T_lidar = np.array(info.lidar_to_sensor_transform, np.float64)
    sensor_T_lidar[:3, 3] *= 0.001
    level_T_lidar = np.stack([invert(level_frame(p)) @ p @ sensor_T_lidar for p in sensor_poses])
    return KeyframeBeams(level_T_lidar, np.sort(np.radians(np.asarray(info.beam_altitude_angles, np.float64))),
                         int(info.columns_per_frame))


def _voxel_rows(keys: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows summed per key: (sorted unique keys, their summed rows)."""
    g = group(keys)
    return g.keys, g.sums(rows)


def build_map(clouds: list[KeyframeCloud], poses: np.ndarray, p: MapParams = MapParams(),
              beams: KeyframeBeams | None = None, chunk: int = 100) -> GlobalMap:
    """Voxel-averaged union of the keyframe clouds (each in its level frame) placed at world_T_level `poses`;
    with the keyframes' `beams`, less what they saw through.

    Summed a chunk of keyframes at a time into per-voxel rows (point sum, view sum, returns, keyframes), so a long
    capture never holds all its placed points at once."""
    if beams is not None and len(beams.level_T_lidar) != len(clouds):
        raise ValueError(f"beams of {len(beams.level_T_lidar)} keyframes for {len(clouds)} keyframe clouds")
    keys, rows = np.zeros(0, np.int64), np.zeros((0, 8))
    for a in range(0, len(clouds), chunk):
        part_keys, part_rows = [], []
        for cloud, pose in zip(clouds[a:a + chunk], poses[a:a + chunk]):
            w = transform_points(pose, cloud.points.astype(np.float64))
            v = cloud.views.astype(np.float64) @ pose[:3, :3].T
            k, r = _voxel_rows(voxel_keys(w, p.voxel_m), np.column_stack([w, v, np.ones(len(w))]))
            part_keys.append(k)
            part_rows.append(np.column_stack([r, np.ones(len(k))]))  # the keyframe saw each of its voxels once
        keys, rows = _voxel_rows(np.concatenate([keys, *part_keys]), np.vstack([rows, *part_rows]))
    if not len(keys):
        return GlobalMap(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64))
    seen_by = rows[:, 7].astype(np.int64)
    keep = seen_by >= p.min_keyframes
    centres = rows[keep, :3] / rows[keep, 6:7]
    view, seen_by = rows[keep, 3:6], seen_by[keep]
    view /= np.maximum(np.linalg.norm(view, axis=1, keepdims=True), 1e-9)
    dropped = 0
    if beams is not None and p.seen_through_keyframes > 0:
        free = seen_through(centres, clouds, poses, beams, p)
        centres, view, seen_by, dropped = centres[~free], view[~free], seen_by[~free], int(free.sum())
    coarse = group(voxel_keys(centres, p.mesh_voxel_m))
    thin_normals = oriented_normals(coarse.sums(centres) / coarse.counts[:, None], coarse.sums(view),
                                    p.normal_radius_m)
    return GlobalMap(centres, thin_normals[coarse.inverse], seen_by, dropped)


def seen_through(points: np.ndarray, clouds: list[KeyframeCloud], poses: np.ndarray, beams: KeyframeBeams,
                 p: MapParams = MapParams()) -> np.ndarray:
    """Mask of the map `points` that `p.seen_through_keyframes` keyframes saw through, judged per
    `free_space_voxel_m` voxel at its mean point (a quarter of the points to test at 10 cm)."""
    thin = group(voxel_keys(points, p.free_space_voxel_m))
    test = SeenThrough(thin.sums(points) / thin.counts[:, None], beams.altitudes_rad, beams.columns,
                       p.free_space_reach_m, window=p.free_space_window)
    for cloud, pose, level_T_lidar in zip(clouds, poses, beams.level_T_lidar):
        test.add_local(to_frame(cloud.points, level_T_lidar), pose @ level_T_lidar)
    return (test.counts >= p.seen_through_keyframes)[thin.inverse]


def oriented_normals(points: np.ndarray, views: np.ndarray, radius: float) -> np.ndarray:
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))
    n = np.asarray(pcd.normals)
    flip = np.einsum("ij,ij->i", n, views) < 0
    n[flip] *= -1
    return n


def write_map(path, m: GlobalMap) -> None:
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(m.points))
    pcd.normals = o3d.utility.Vector3dVector(m.normals)
    o3d.io.write_point_cloud(str(path), pcd)


def read_map(path) -> GlobalMap:
    pcd = o3d.io.read_point_cloud(str(path))
    pts = np.asarray(pcd.points)
    normals = np.asarray(pcd.normals) if pcd.has_normals() else np.zeros_like(pts)
    return GlobalMap(pts, normals, np.zeros(len(pts), np.int64))


def scene_mesh(m: GlobalMap, p: MapParams = MapParams()) -> o3d.geometry.TriangleMesh:
    """Screened Poisson surface of the map (oriented normals), trimmed where the map gives it no support: the
    lowest-density vertices and those farther than `max_mesh_distance_m` from every map point; and without its few
    zero-area triangles (no normal: a body vertex nearest one got a NaN collision depth in `hisc4d eval`)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(m.points))
    pcd.normals = o3d.utility.Vector3dVector(m.normals)
    pcd = pcd.voxel_down_sample(p.mesh_voxel_m)
    pcd.normalize_normals()
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=p.poisson_depth)
    densities = np.asarray(densities)
    verts = np.asarray(mesh.vertices)
    far, _ = cKDTree(m.points).query(verts, distance_upper_bound=p.max_mesh_distance_m)
    cut = (densities < np.quantile(densities, p.density_quantile)) | ~np.isfinite(far)
    mesh.remove_vertices_by_mask(cut)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    mesh.remove_triangles_by_mask(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
                                  < 1e-12)
    mesh.remove_unreferenced_vertices()
    mesh.compute_vertex_normals()
    return mesh
