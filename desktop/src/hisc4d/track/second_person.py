"""The second person's Baselines (paper Sec. 5): 1, its suit alone; 2, its suit's pose placed by ICP of the body's
visible vertices to its LiDAR points, with the yaw of R_WI refined as for the first person (paper eq. 7)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from hisc4d.body.layer import BodyModel
from hisc4d.localize.first_person import procrustes_yaw, yaw_matrix
from hisc4d.localize.imu_pose import place
from hisc4d.metrics.scene import visible_vertices
from hisc4d.track.frames import to_sensor

CHUNK = 200  # frames posed at once


@dataclass
class IcpParams:
    iterations: int = 12
    max_pair_m: float = 0.3  # a visible vertex farther than this from every point has no partner
    min_points: int = 30     # fewer cropped points than this: the frame keeps the tracked position
    min_pairs: int = 20


def posed(body: BodyModel, poses: np.ndarray, trans: np.ndarray, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (F, V, 3) and joints (F, 24, 3) of the body model, float32."""
    vs, js = [], []
    with torch.no_grad():
        for s in range(0, len(poses), CHUNK):
            o = body(torch.as_tensor(poses[s:s + CHUNK], dtype=body.dtype), torch.as_tensor(betas, dtype=body.dtype),
                     torch.as_tensor(trans[s:s + CHUNK], dtype=body.dtype))
            vs.append(o.vertices.float().numpy())
            js.append(o.joints.float().numpy())
    return np.concatenate(vs), np.concatenate(js)


def refine_yaw(suit_poses: np.ndarray, suit_trans: np.ndarray, world_T_suit: np.ndarray, pelvis_rest: np.ndarray,
               imu_pelvis: np.ndarray, tracked_xy: np.ndarray, accepted: np.ndarray, start: int):
    """Eq. 7 for the second person: the turn about gravity that best maps the suit's pelvis path onto the tracked
    one, both taken from the start frame (the second person does not start at W's origin). Returns the re-placed
    poses and translations (before any shift) and the yaw in radians."""
    a = imu_pelvis[accepted, :2] - imu_pelvis[start, :2]
    b = tracked_xy[accepted] - tracked_xy[start]
    yaw = procrustes_yaw(a, b)
    poses, trans = place(suit_poses, suit_trans, yaw_matrix(yaw) @ world_T_suit, pelvis_rest)
    return poses, trans, yaw


def icp_translation(vertices_world: np.ndarray, world_T_lidar: np.ndarray, points_world: np.ndarray,
                    beam_altitudes_deg: np.ndarray, columns: int, p: IcpParams,
                    kept: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, int]:
    """Translation-only ICP of the body's vertices visible from the LiDAR (hidden point removal, one a range-image
    pixel) onto the person's points: returns the shift (3,) and the pairs of the last iteration. Rotation is left
    to the suit: a partial view of a body fixes its position far better than its turn. `kept`: mask of the world
    points (n, 3) that the cropping would keep; a visible vertex it would drop (one within the static map's
    tolerance of the floor: a foot) has no point to pair with, and pairing it with the nearest kept point, higher
    up the leg, lifts the body."""
    local = to_sensor(world_T_lidar, vertices_world)
    vis = vertices_world[visible_vertices(local, beam_altitudes_deg, columns)]
    if len(vis) == 0:  # no vertex inside the beams' field of view
        return np.zeros(3), 0
    tree = cKDTree(points_world)
    shift = np.zeros(3)
    pairs = 0
    for _ in range(p.iterations):
        d, j = tree.query(vis + shift, distance_upper_bound=p.max_pair_m)
        ok = np.isfinite(d)
        if kept is not None:
            ok &= kept(vis + shift)
        pairs = int(ok.sum())
        if pairs < p.min_pairs:
            return shift, pairs
        step = (points_world[j[ok]] - (vis[ok] + shift)).mean(0)
        shift += step
        if np.linalg.norm(step) < 1e-4:
            break
    return shift, pairs
