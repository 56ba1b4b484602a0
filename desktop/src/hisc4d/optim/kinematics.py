"""One person's shaped body for the optimizer: the kinematic chain with the root held at identity, skinning of
chosen vertices only, and the rigid placement by the global rotation and translation.

Splitting the root off lets stages 1 and 2 (translation, global rotation) skin the body once per stage and move it
rigidly at every iteration; only stage 3 pays for skinning at every iteration. There, skinning a vertex set is one
matrix product: x_v = sum_j w_vj A_j [r_v; 1] = (w_v (x) [r_v; 1]) . vec(A), with the constant (N, 24 * 4) matrix of
w_vj [r_v; 1] (`skin_matrix`) and the per-frame world transforms A_j (rotation and translation folded in), so that the
backward pass is one matrix product too.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.body.lbs import axis_angle_to_matrix, rigid_chain, vertex_normals

HEAD = 15  # SMPL joint index


@dataclass
class LocalPose:
    """The body posed with its root at identity (pelvis at its rest place, no translation)."""
    joints: torch.Tensor     # (K, 24, 3)
    rotations: torch.Tensor  # (K, 24, 3, 3) joint rotations relative to the root
    skin: torch.Tensor       # (K, 24, 12) skinning transforms, rows of 3x4


@dataclass
class BodyKinematics:
    parents: list[int]
    rest_joints: torch.Tensor   # (24, 3) of this shape
    v_shaped: torch.Tensor      # (V, 3)
    rest_normals: torch.Tensor  # (V, 3)
    weights: torch.Tensor       # (V, 24)
    faces: torch.Tensor         # (F, 3)

    @classmethod
    def of(cls, body: BodyModel, betas: np.ndarray, device: torch.device) -> "BodyKinematics":
        dtype = body.dtype
        b = torch.zeros(body.num_betas, dtype=dtype)
        given = torch.as_tensor(np.asarray(betas), dtype=dtype)[: body.num_betas]
        b[: given.numel()] = given
        v_shaped = body.v_template + (b @ body.shapedirs).view(-1, 3)
        rest_joints = body.j_template + (b @ body.j_shapedirs).view(-1, 3)
        normals = vertex_normals(v_shaped[None], body.faces)[0]
        to = dict(device=device)
        return cls(body.parents, rest_joints.to(**to), v_shaped.to(**to), normals.to(**to),
                   body.weights.to(**to), body.faces.to(**to))

    @property
    def pelvis(self) -> torch.Tensor:
        return self.rest_joints[0]

    def local_pose(self, body_pose: torch.Tensor) -> LocalPose:
        """body_pose (K, 69) axis-angle of joints 1..23 -> the body with its root at identity."""
        k = body_pose.shape[0]
        pose = torch.cat([body_pose.new_zeros(k, 3), body_pose], 1).view(k, 24, 3)
        joints, skin = rigid_chain(axis_angle_to_matrix(pose), self.rest_joints.expand(k, -1, -1), self.parents)
        return LocalPose(joints, skin[:, :, :3, :3], skin[:, :, :3, :].reshape(k, 24, 12))

    def skin_matrix(self, index: torch.Tensor) -> torch.Tensor:
        """(..., N, 96) rows w_vj [r_v; 1] (joint-major) of vertices `index` ((N,) or (K, N)), for `skin_world`."""
        w = self.weights[index]
        rest = torch.cat([self.v_shaped[index], torch.ones_like(self.v_shaped[index][..., :1])], -1)
        return (w[..., :, None] * rest[..., None, :]).flatten(-2)

    def normal_matrix(self, index: torch.Tensor) -> torch.Tensor:
        """(..., N, 72) rows w_vj n_v of the rest normals, for `skin_world` (normals)."""
        return (self.weights[index][..., :, None] * self.rest_normals[index][..., None, :]).flatten(-2)

    def world_transforms(self, local: LocalPose, rotation: torch.Tensor, trans: torch.Tensor) -> torch.Tensor:
        """(K, 24, 3, 4) skinning transforms in the world: the root's rotation about the rest pelvis and the
        translation composed onto each joint's."""
        skin = local.skin.view(-1, 24, 3, 4)
        rot = rotation[:, None] @ skin[..., :3]
        shift = self.pelvis + trans - (rotation @ self.pelvis[:, None])[..., 0]
        moved = (rotation[:, None] @ skin[..., 3:])[..., 0] + shift[:, None]
        return torch.cat([rot, moved[..., None]], -1)


class FrameSkin(torch.autograd.Function):
    """Skinning of a different vertex set in every frame as one sparse product: rows (frame, vertex), columns
    (frame, joint, component), the non-zero w_vj [r_v; 1] only (a vertex has 2.3 weighted joints on average, not
    24). Built once per stage; its transpose is kept for the backward pass."""

    @staticmethod
    def forward(ctx, blocks: torch.Tensor, matrix: torch.Tensor, transposed: torch.Tensor) -> torch.Tensor:
        ctx.transposed = transposed
        return matrix @ blocks

    @staticmethod
    def backward(ctx, grad: torch.Tensor):
        return ctx.transposed @ grad, None, None


@dataclass
class PerFrameSkin:
    matrix: torch.Tensor      # sparse CSR (K * N, K * 96)
    transposed: torch.Tensor  # sparse CSR (K * 96, K * N)
    shape: tuple[int, int]    # (K, N)

    @classmethod
    def of(cls, kin: "BodyKinematics", index: torch.Tensor) -> "PerFrameSkin":
        """The vertices index (K, N) of each frame, from the body's non-zero skinning weights."""
        k, n = index.shape
        frame, vertex, joint = torch.nonzero(kin.weights[index], as_tuple=True)  # row-major: rows and columns sorted
        ids = index[frame, vertex]
        rest = torch.cat([kin.v_shaped[ids], torch.ones_like(kin.v_shaped[ids][:, :1])], -1)  # (P, 4)
        values = (kin.weights[ids, joint][:, None] * rest).reshape(-1)
        rows = (frame * n + vertex).repeat_interleave(4)
        cols = ((frame * 24 + joint) * 4)[:, None].add(torch.arange(4, device=index.device)).reshape(-1)
        size = (k * n, k * 96)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Sparse CSR tensor support is in beta", UserWarning)
            # 32-bit indices: the CPU's sparse kernels take them as they are (64-bit ones are converted every call)
            matrix = torch.sparse_csr_tensor(_row_starts(rows, k * n).int(), cols.int(), values, size,
                                             check_invariants=False)
            order = torch.argsort(cols, stable=True)  # by column, rows still ascending within one
            transposed = torch.sparse_csr_tensor(_row_starts(cols[order], k * 96).int(), rows[order].int(),
                                                 values[order], size[::-1], check_invariants=False)
        return cls(matrix, transposed, (k, n))


def _row_starts(rows: torch.Tensor, count: int) -> torch.Tensor:
    return torch.cat([rows.new_zeros(1), torch.cumsum(torch.bincount(rows, minlength=count), 0)])


def skin_world(transforms: torch.Tensor, matrix: torch.Tensor | PerFrameSkin) -> torch.Tensor:
    """(K, N, 3) world points of a vertex set: transforms (K, 24, 3, 4) from `world_transforms`, matrix (N, 96) from
    `skin_matrix` (the same vertices in every frame: one dense product over all frames) or a `PerFrameSkin`; with
    (N, 72) from `normal_matrix`, the (unnormalised) normals."""
    k = transforms.shape[0]
    if isinstance(matrix, PerFrameSkin):
        blocks = transforms.transpose(-1, -2).reshape(k * 96, 3)
        return FrameSkin.apply(blocks, matrix.matrix, matrix.transposed).view(*matrix.shape, 3)
    width = matrix.shape[-1] // 24
    blocks = transforms[..., :width].transpose(-1, -2).reshape(k, 24 * width, 3)
    return (matrix @ blocks.permute(1, 0, 2).reshape(24 * width, 3 * k)).view(-1, k, 3).transpose(0, 1)


def root_rotation(delta: torch.Tensor, initial: torch.Tensor) -> torch.Tensor:
    """R = exp(delta) R_init: the global rotation as a world-frame correction of the initial one (no axis-angle
    wrap at 180 degrees, where world placements folded into pose[:3] often are)."""
    return axis_angle_to_matrix(delta) @ initial


def place(x_local: torch.Tensor, rotation: torch.Tensor, trans: torch.Tensor, pelvis: torch.Tensor) -> torch.Tensor:
    """World positions (K, N, 3): SMPL turns the body about its rest pelvis, then translates it."""
    shift = pelvis + trans - (rotation @ pelvis[:, None])[..., 0]
    return torch.baddbmm(shift[:, None], x_local, rotation.transpose(1, 2))
