"""The scene-aware terms L_scene (paper Sec. 3.3.3), on signed distances s(v) from `SceneField` (one field lookup per
iteration serves both terms)."""

from __future__ import annotations

import torch


def foot_contact(left_distance: torch.Tensor, right_distance: torch.Tensor, stable: torch.Tensor) -> torch.Tensor:
    """L_cont = 1/k sum_{j=1}^{k} sum_{v in F_j} 1/|F_j| min_{p in S} ||v - p||_2^2

    F_j: the vertices of the foot stable in frame j (stable (k, 2)), S the scene; the squared distance to the
    nearest scene surface is the squared signed distance s(v)^2; left_distance, right_distance (k, n) are s(v) of
    each foot's vertices."""
    total = left_distance.new_zeros(())
    for side, d in enumerate((left_distance, right_distance)):
        total = total + (d.square().mean(-1) * stable[:, side]).sum()
    return total / left_distance.shape[0]


def scene_collision(signed_distance: torch.Tensor, frames: int | None = None,
                    tolerance: float = 0.0) -> torch.Tensor:
    """L_coll = 1/k sum_{i=1}^{k} sum_{v in M_i} max(0, (S_v - v) . n_{S_v} - delta)

    S_v the closest scene point to vertex v, n_{S_v} the scene's unit normal there; (S_v - v) . n_{S_v} = -s(v),
    minus the signed distance (k, N) of the vertices, positive for a vertex behind the surface. `frames`: k when
    signed_distance holds only some vertices of the k frames (flat), those that can reach the surface. delta
    (`tolerance`, the paper's 0): the scene mesh's own accuracy. A mesh made from LiDAR returns is a centimetre or two
    off the true surface either way; pushing every foot out of the bumps above the true floor lifts the body on
    average (the demo's wearer: global MPJPE 51.3 mm with 0, 50.1 with 2 cm)."""
    k = signed_distance.shape[0] if frames is None else frames
    return torch.relu(-signed_distance - tolerance).sum() / k
