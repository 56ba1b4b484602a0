"""Signed distance to the scene mesh, built once and sampled in torch with gradients.

s(x) = sign((x - S_x) . n_{S_x}) |x - S_x|, S_x the closest scene point and n its triangle's normal: positive on
the side the normals face, negative behind the surface, so scene meshes need not be closed. Open3D's
RaycastingScene finds the closest points (a BVH, not a search over the whole scene) at the nodes of a two-level
grid over the region the people visit: coarse nodes at the corners of blocks of `block` fine voxels, and fine nodes
(`voxel` apart) only in the blocks near a surface. Trilinear interpolation between the nodes is exact for planes
and its gradient is the surface normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import torch
from scipy import ndimage

CHUNK = 1 << 20


def _closest_signed(scene: o3d.t.geometry.RaycastingScene, normals: np.ndarray, points: np.ndarray) -> np.ndarray:
    out = np.empty(len(points), np.float32)
    for start in range(0, len(points), CHUNK):
        p = points[start : start + CHUNK].astype(np.float32)
        r = scene.compute_closest_points(o3d.core.Tensor(p))
        offset = p - r["points"].numpy()
        n = normals[r["primitive_ids"].numpy()]
        side = np.where(np.einsum("ij,ij->i", offset, n) < 0, -1.0, 1.0)
        out[start : start + CHUNK] = side * np.linalg.norm(offset, axis=1)
    return out


def _corners(sx: int, sy: int, sz: int, device) -> torch.Tensor:
    """Offsets of a cell's 8 nodes in a flat node array with strides (sx, sy, sz), x slowest."""
    return torch.tensor([dx * sx + dy * sy + dz * sz for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)], device=device)


def _trilinear(values: torch.Tensor, start: torch.Tensor, corners: torch.Tensor,
               frac: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Interpolate values[start + corner] over the 8 corners of each cell (one gather), and the value's derivative
    by frac (P, 3)."""
    c = values.index_select(0, (start[:, None] + corners).view(-1)).view(-1, 2, 2, 2)  # [x, y, z]
    fx, fy, fz = frac[:, 0, None, None], frac[:, 1, None], frac[:, 2]
    dcx = c[:, 1] - c[:, 0]                                   # (P, 2, 2) over y, z
    cx = c[:, 0] + fx * dcx
    dxy_dy = cx[:, 1] - cx[:, 0]                              # (P, 2) over z
    cxy = cx[:, 0] + fy * dxy_dy
    dxy_dx = dcx[:, 0] + fy * (dcx[:, 1] - dcx[:, 0])
    dz = cxy[:, 1] - cxy[:, 0]
    value = cxy[:, 0] + fz * dz
    both = torch.stack([dxy_dx, dxy_dy], 1)                   # (P, 2, 2): d/dx, d/dy over z
    grad_xy = both[..., 0] + fz[:, None] * (both[..., 1] - both[..., 0])
    return value, torch.cat([grad_xy, dz[:, None]], 1)


class _Lookup(torch.autograd.Function):
    """s(x) with its gradient taken in the forward pass: one autograd node instead of some forty per lookup."""

    @staticmethod
    def forward(ctx, x: torch.Tensor, field: "SceneField") -> torch.Tensor:
        value, grad = field._value_and_gradient(x.detach())
        ctx.save_for_backward(grad)
        return value

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        (grad,) = ctx.saved_tensors
        return grad_out[:, None] * grad, None


@dataclass
class SceneField:
    origin: torch.Tensor      # (3,) world position of the first node
    voxel: float              # fine node spacing, m
    block: int                # fine voxels per block edge
    blocks: tuple[int, int, int]
    coarse: torch.Tensor      # ((bx+1)(by+1)(bz+1),) signed distance at the block corners
    table: torch.Tensor       # (bx*by*bz,) index of the block's fine nodes, -1 where none
    fine: torch.Tensor        # (n_fine * (block+1)^3,)

    @classmethod
    def build(cls, vertices: np.ndarray, faces: np.ndarray, region_min: np.ndarray, region_max: np.ndarray,
              occupied: np.ndarray | None = None, voxel: float = 0.02, block: int = 8, band: float = 0.1,
              device: str | torch.device = "cpu") -> "SceneField":
        """The field over the box [region_min, region_max]; `occupied` (N, 3) world points (where bodies may be)
        restricts the fine blocks to those within one block of them; `band`: fine nodes where the surface is
        nearer than this to a block."""
        vertices = np.asarray(vertices, np.float64)
        faces = np.asarray(faces, np.int64)
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32)))
        tri = vertices[faces]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        edge = voxel * block
        origin = np.floor(np.asarray(region_min) / edge) * edge
        nb = np.maximum(np.ceil((np.asarray(region_max) - origin) / edge).astype(int), 1)
        corners = np.stack(np.meshgrid(*[np.arange(n + 1) for n in nb], indexing="ij"), -1).reshape(-1, 3)
        coarse = _closest_signed(scene, normals, origin + corners * edge)
        grid = coarse.reshape(tuple(nb + 1))
        # a block is near the surface when a corner is within half its diagonal plus the band
        near_corner = np.abs(grid) < 0.5 * np.sqrt(3) * edge + band
        near = np.zeros(tuple(nb), bool)
        for d in np.ndindex(2, 2, 2):
            near |= near_corner[d[0] : d[0] + nb[0], d[1] : d[1] + nb[1], d[2] : d[2] + nb[2]]
        if occupied is not None:
            cells = np.floor((np.asarray(occupied) - origin) / edge).astype(int)
            cells = cells[np.all((cells >= 0) & (cells < nb), axis=1)]
            used = np.zeros(tuple(nb), bool)
            used[tuple(cells.T)] = True
            near &= ndimage.binary_dilation(used, np.ones((3, 3, 3), bool))
        chosen = np.argwhere(near)
        table = np.full(int(np.prod(nb)), -1, np.int64)
        table[np.ravel_multi_index(tuple(chosen.T), tuple(nb))] = np.arange(len(chosen))
        local = np.stack(np.meshgrid(*[np.arange(block + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
        nodes = (origin + (chosen[:, None] * block + local[None]) * voxel).reshape(-1, 3)
        fine = _closest_signed(scene, normals, nodes) if len(nodes) else np.zeros(0, np.float32)
        t = lambda a, kind=torch.float32: torch.as_tensor(a, dtype=kind, device=device)
        return cls(t(origin), voxel, block, tuple(int(n) for n in nb), t(coarse), t(table, torch.long), t(fine))

    @property
    def fine_blocks(self) -> int:
        return int((self.table >= 0).sum())

    def signed_distance(self, x: torch.Tensor) -> torch.Tensor:
        """s(x) for (..., 3) world points (float32 or float64); differentiable in x. Outside the region the
        nearest border value."""
        shape = x.shape[:-1]
        p = x.reshape(-1, 3)
        if p.requires_grad:
            return _Lookup.apply(p, self).reshape(shape)
        return self._value_and_gradient(p)[0].reshape(shape)

    def _value_and_gradient(self, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """s and ds/dx of (P, 3) points: fine nodes where the block has them, else the block corners."""
        bx, by, bz = self.blocks
        m, n1 = self.block, self.block + 1
        top = torch.tensor([bx * m, by * m, bz * m], dtype=p.dtype, device=p.device) - 1e-4
        g = (p - self.origin.to(p.dtype)) * (1.0 / self.voxel)  # fine voxel units
        clamped = torch.minimum(g.clamp(min=0.0), top)
        inside = (clamped == g).to(p.dtype)  # clamped coordinates have no gradient
        cell = clamped.floor()
        frac = clamped - cell
        cell = cell.long()
        b = torch.div(cell, m, rounding_mode="floor")
        bid = self.table[(b * torch.tensor([by * bz, bz, 1], device=p.device)).sum(-1)]
        # every point through the fine nodes (most are in fine blocks), those without them again through the coarse
        if self.fine.numel():
            within = (cell - b * m) * torch.tensor([n1 * n1, n1, 1], device=p.device)
            start = bid.clamp(min=0) * n1 ** 3 + within.sum(-1)
            value, grad = _trilinear(self.fine.to(p.dtype), start, _corners(n1 * n1, n1, 1, p.device), frac)
            grad = grad * (1.0 / self.voxel)
        else:
            value, grad = p.new_empty(len(p)), p.new_empty(len(p), 3)
        coarse = torch.nonzero(bid < 0).squeeze(1)
        if len(coarse):
            bc = b[coarse]
            sx, sy = (by + 1) * (bz + 1), bz + 1
            v, d = _trilinear(self.coarse.to(p.dtype), (bc * torch.tensor([sx, sy, 1], device=p.device)).sum(-1),
                              _corners(sx, sy, 1, p.device), clamped[coarse] / m - bc)
            value[coarse], grad[coarse] = v, d / (self.voxel * m)
        return value, grad * inside
