"""The scene-aware terms L_scene (paper Sec. 3.3.3), on the signed distance of `SceneField`."""

from __future__ import annotations

import torch

from hisc4d.optim.scene_field import SceneField


def foot_contact(left: torch.Tensor, right: torch.Tensor, stable: torch.Tensor, field: SceneField) -> torch.Tensor:
    """L_cont = 1/k sum_{j=1}^{k} sum_{v in F_j} 1/|F_j| min_{p in S} ||v - p||_2^2

    F_j: the vertices of the foot stable in frame j (left, right (k, n, 3); stable (k, 2)), S the scene; the
    squared distance to the nearest scene surface is the squared signed distance."""
    total = left.new_zeros(())
    for side, foot in enumerate((left, right)):
        d2 = field.signed_distance(foot).square().mean(-1)
        total = total + (d2 * stable[:, side]).sum()
    return total / left.shape[0]


def scene_collision(vertices: torch.Tensor, field: SceneField) -> torch.Tensor:
    """L_coll = 1/k sum_{i=1}^{k} sum_{v in M_i} max(0, (S_v - v) . n_{S_v})

    S_v the closest scene point to vertex v, n_{S_v} the scene's unit normal there; (S_v - v) . n_{S_v} is minus
    the signed distance, positive for a vertex behind the surface. vertices (k, N, 3)."""
    return torch.relu(-field.signed_distance(vertices)).sum() / vertices.shape[0]
