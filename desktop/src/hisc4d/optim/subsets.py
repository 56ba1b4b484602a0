"""The vertices the losses look at, chosen once per body: skinning all 13,348 vertices of the open model at every
iteration would cost ten times more and the terms do not need them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hisc4d.body.regions import PENETRATION_PAIRS, BodyRegions


def voxel_subsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """Indices of one point per voxel (the first), sorted."""
    _, first = np.unique(np.floor(points / voxel).astype(np.int64), axis=0, return_index=True)
    return np.sort(first)


@dataclass
class LossVertices:
    index: torch.Tensor                 # (N,) vertex ids skinned at every iteration
    collision: torch.Tensor             # positions in `index` of the L_coll vertices
    left_foot: torch.Tensor             # positions in `index` of each foot's heel and toe vertices
    right_foot: torch.Tensor
    region_pairs: list[tuple[torch.Tensor, torch.Tensor]]  # positions in `index`, per pair of regions of L_pen

    @classmethod
    def choose(cls, rest: np.ndarray, regions: BodyRegions, collision_voxel: float, penetration_voxel: float,
               toe_stride: int, device: torch.device) -> "LossVertices":
        collision = voxel_subsample(rest, collision_voxel)
        per_region = {name: ids[voxel_subsample(rest[ids], penetration_voxel)] for name, ids in regions.parts.items()}
        feet = {side: np.concatenate([regions.heel[side], regions.toe[side][::toe_stride]]) for side in ("left", "right")}
        groups = [collision, feet["left"], feet["right"], *per_region.values()]
        index = np.unique(np.concatenate(groups))
        where = lambda ids: torch.as_tensor(np.searchsorted(index, ids), device=device)
        # both ways round: a hand inside the torso and the torso inside the hand
        pairs = [(where(per_region[a]), where(per_region[b])) for a, b in PENETRATION_PAIRS]
        pairs += [(b, a) for a, b in pairs]
        return cls(torch.as_tensor(index, device=device), where(collision), where(feet["left"]),
                   where(feet["right"]), pairs)
