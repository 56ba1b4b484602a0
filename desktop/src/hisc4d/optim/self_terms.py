"""The self-constraint terms L_self (paper Sec. 3.3.2) and the stable-foot test they share with L_cont."""

from __future__ import annotations

import torch

EPS = 1e-12


def stable_feet(left: torch.Tensor, right: torch.Tensor, max_move: float = 0.02) -> torch.Tensor:
    """(k, 2) bool: foot stable in frame i (left, right).

    A foot is stable when its vertices moved less than `max_move` (2 cm) on average since the previous frame and
    less than the other foot's; left, right (k, n, 3) are each foot's vertices. Frame 1 takes frame 2's answer."""
    move = torch.stack([(f[1:] - f[:-1]).norm(dim=-1).mean(-1) for f in (left, right)], -1)  # (k-1, 2)
    move = torch.cat([move[:1], move], 0)
    other = move.flip(-1)
    return (move < max_move) & (move < other)


def foot_sliding(left: torch.Tensor, right: torch.Tensor, stable: torch.Tensor) -> torch.Tensor:
    """L_sld = 1/(k-1) sum_{j=2}^{k} ||E(F_j) - E(F_{j-1})||_2

    F_j: the vertices of the foot stable in frame j (the same vertices taken in frames j and j-1), E their mean;
    left, right (k, n, 3) the feet's vertices, stable (k, 2) from `stable_feet`. Frames without a stable foot add
    nothing."""
    total = left.new_zeros(())
    for side, foot in enumerate((left, right)):
        centre = foot.mean(1)
        step = centre[1:] - centre[:-1]
        dist = torch.sqrt(step.square().sum(-1) + EPS)
        total = total + (dist * stable[1:, side]).sum()
    return total / max(left.shape[0] - 1, 1)


def pose_prior(body_pose: torch.Tensor, imu_pose: torch.Tensor, iteration: int) -> torch.Tensor:
    """L_prior = 1/iter 1/k sum_{i=1}^{k} ||theta*_i - theta^I_i||_2^2

    theta*_i (k, 69) the optimized joint rotations, theta^I_i the inertial suit's, iter the iteration (from 1):
    the pull to the IMU poses fades as the optimization goes on."""
    return (body_pose - imu_pose).square().sum(-1).mean() / max(iteration, 1)


def penetration_partners(vertices: torch.Tensor, region_pairs: list[tuple[torch.Tensor, torch.Tensor]],
                         max_distance: float = 0.1) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """For each pair (A, B) of regions and frame i: b = argmin_{b in B} ||a - b|| of every a in A, kept where b is
    within `max_distance` (a distant region's nearest vertex says nothing about inside): flat (frame, a, b) indices
    into vertices (k, N, 3). No gradient; refreshed now and then, not at every iteration."""
    frames, inner, outer = [], [], []
    distances = {}
    with torch.no_grad():
        for ia, ib in region_pairs:
            # a pair and its reverse share one distance matrix
            d = distances.pop((id(ib), id(ia)), None)
            d = d.transpose(1, 2) if d is not None else torch.cdist(vertices[:, ia], vertices[:, ib])
            distances[(id(ia), id(ib))] = d
            dist, nearest = d.min(-1)
            f, j = torch.nonzero(dist < max_distance, as_tuple=True)
            frames.append(f)
            inner.append(ia[j])
            outer.append(ib[nearest[f, j]])
    return torch.cat(frames), torch.cat(inner), torch.cat(outer)


def penetration_depth(vertices: torch.Tensor, normals: torch.Tensor,
                      partners: tuple[torch.Tensor, torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """(b - a) . n_b of each pair (frame, a, b) of `penetration_partners`: positive where a lies behind b's surface.
    vertices, normals (k, N, 3); the normals are made unit here, only at the b of a pair."""
    frame, a, b = partners
    n_b = torch.nn.functional.normalize(normals[frame, b], dim=-1)
    return ((vertices[frame, b] - vertices[frame, a]) * n_b).sum(-1)


def self_penetration(vertices: torch.Tensor, normals: torch.Tensor,
                     partners: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
                     allowed: torch.Tensor | None = None) -> torch.Tensor:
    """L_pen = 1/k sum_{i=1}^{k} sum_{(A,B)} sum_{a in A} max(0, (b - a) . n_b - d0_ab),  b = argmin_{b in B} ||a - b||

    A, B: vertex sets of two body regions in vertices (k, N, 3), n_b the outward normal at b (normals (k, N, 3));
    the pairs (frame, a, b) from `penetration_partners`. a is inside region B when it lies behind b's surface. The
    paper writes (a - b) . n_b, which penalises the same pairs with inward normals. d0_ab (`allowed`, one per pair,
    default 0): the depth the same pair already has in the inertial suit's pose, max(0, .) of it. Linear blend
    skinning sinks an arm hanging at the side into the torso by itself; with d0 = 0 the term pushes such arms out,
    away from the pose the suit measured."""
    depth = penetration_depth(vertices, normals, partners)
    if allowed is not None:
        depth = depth - allowed
    return torch.relu(depth).sum() / vertices.shape[0]
