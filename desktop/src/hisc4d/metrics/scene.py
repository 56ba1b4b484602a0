"""Metrics of a body against the scene and the LiDAR points: L_coll, CD_v2p (paper Sec. 5.2) and the map's
distance to the true scene."""

from __future__ import annotations

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree


def _raycasting(vertices: np.ndarray, faces: np.ndarray) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
                        o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    return scene


def l_coll(body_vertices: np.ndarray, scene_vertices: np.ndarray, scene_faces: np.ndarray) -> float:
    """L_coll, human-scene collision: (1/k) sum_i sum_{v in M_i} max(0, (S_v - v) . n_{S_v}), S_v the closest point
    of the scene mesh to body vertex v and n_{S_v} the unit normal of its triangle (a vertex behind the surface
    counts its depth). Metres summed over vertices, averaged over the k frames. body_vertices (k, V, 3)."""
    scene = _raycasting(scene_vertices, scene_faces)
    v = np.asarray(body_vertices, np.float64)
    flat = o3d.core.Tensor(v.reshape(-1, 3).astype(np.float32))
    ans = scene.compute_closest_points(flat)
    s = ans["points"].numpy().astype(np.float64)
    n = ans["primitive_normals"].numpy().astype(np.float64)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    depth = np.maximum(0.0, np.einsum("ij,ij->i", s - v.reshape(-1, 3), n))
    return float(depth.reshape(v.shape[0], -1).sum(axis=1).mean())


def visible_vertices(vertices_lidar: np.ndarray, beam_altitudes_deg: np.ndarray, columns: int) -> np.ndarray:
    """Indices of the vertices a LiDAR at the origin would see, as CD_v2p wants them: Hidden Point Removal (Katz et
    al.) from the sensor, then those within the beams' vertical field of view, then one vertex per range-image
    pixel (the nearest), which brings the mesh to the LiDAR's resolution."""
    v = np.asarray(vertices_lidar, np.float64)
    if len(v) < 4:
        return np.arange(len(v))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(v))
    diameter = np.linalg.norm(v.max(0) - v.min(0))
    radius = max(np.linalg.norm(v, axis=1).max(), diameter) * 100.0
    _, idx = cloud.hidden_point_removal(np.zeros(3), radius)
    idx = np.asarray(idx, np.int64)
    p = v[idx]
    r = np.linalg.norm(p, axis=1)
    elevation = np.degrees(np.arcsin(p[:, 2] / np.maximum(r, 1e-12)))
    alt = np.sort(np.asarray(beam_altitudes_deg, np.float64))
    half = 0.5 * np.median(np.diff(alt)) if len(alt) > 1 else 0.5
    inside = (elevation >= alt[0] - half) & (elevation <= alt[-1] + half)
    idx, p, r, elevation = idx[inside], p[inside], r[inside], elevation[inside]
    if len(idx) == 0:  # the body is outside the beams' field of view: nothing is visible
        return idx
    row = np.abs(elevation[:, None] - alt[None, :]).argmin(axis=1)
    col = np.floor((np.arctan2(p[:, 1], p[:, 0]) % (2 * np.pi)) / (2 * np.pi) * columns).astype(np.int64) % columns
    pixel = row * columns + col
    order = np.lexsort((r, pixel))  # by pixel, nearest first
    first = np.concatenate([[True], np.diff(pixel[order]) != 0])
    return np.sort(idx[order][first])


def cd_v2p(visible: np.ndarray, points: np.ndarray, squared: bool = False) -> float:
    """CD_v2p, from the N visible body vertices p_i to the M LiDAR points of the person v_j:
        (1/N) sum_i min_j ||p_i - v_j||_2  (squared in the printed equation). One direction only. Metres."""
    d, _ = cKDTree(np.asarray(points, np.float64)).query(np.asarray(visible, np.float64))
    return float(np.mean(d ** 2 if squared else d))


def mesh_distance(vertices: np.ndarray, faces: np.ndarray):
    """A function giving the distance of (n, 3) points to the mesh's surface (for cd_foot's ground)."""
    scene = _raycasting(vertices, faces)

    def distance(points: np.ndarray) -> np.ndarray:
        return scene.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy().astype(np.float64)

    return distance


def map_to_scene_distance(map_points: np.ndarray, scene_vertices: np.ndarray, scene_faces: np.ndarray) -> float:
    """The map's Chamfer distance to the true scene, map to scene: mean over map points of the distance to the
    nearest point of the scene's surface (the scene mesh, exactly, not a sampling of it). Metres."""
    scene = _raycasting(scene_vertices, scene_faces)
    d = scene.compute_distance(o3d.core.Tensor(np.asarray(map_points, np.float32)))
    return float(np.mean(d.numpy().astype(np.float64)))
