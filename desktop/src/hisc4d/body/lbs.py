"""The SMPL forward pass as one readable function: shape, pose correctives, joints, linear blend skinning.

Batched, differentiable, device- and dtype-agnostic (CPU or CUDA, float32 or float64).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import torch


@dataclass
class BodyOutput:
    vertices: torch.Tensor          # (B, V, 3) metres
    joints: torch.Tensor            # (B, 24, 3) metres
    joint_rotations: torch.Tensor   # (B, 24, 3, 3) global rotation of every joint
    faces: torch.Tensor             # (F, 3)
    incidence: torch.Tensor | None = None  # sparse (V, F) vertex-face incidence, see face_incidence()

    @cached_property
    def vertex_normals(self) -> torch.Tensor:
        """(B, V, 3) unit outward normals, computed when first asked for (most losses never need them)."""
        return vertex_normals(self.vertices, self.faces, self.incidence)


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues' formula for (..., 3) axis-angle vectors; exact at zero angle, smooth gradients near it."""
    angle2 = (aa * aa).sum(-1, keepdim=True)
    angle = torch.sqrt(angle2 + torch.finfo(aa.dtype).tiny)
    small = angle2 < 1e-12
    # sin(x)/x and (1 - cos x)/x^2, by their Taylor series where x is tiny
    a = torch.where(small, 1 - angle2 / 6, torch.sin(angle) / angle)
    b = torch.where(small, 0.5 - angle2 / 24, (1 - torch.cos(angle)) / (angle * angle))
    x, y, z = aa.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(aa.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device)
    # k @ k = a a^T - |a|^2 I, written out: elementwise work instead of many tiny matrix products
    kk = aa[..., :, None] * aa[..., None, :] - angle2[..., None] * eye
    return eye + a[..., None] * k + b[..., None] * kk


def rigid_chain(rotations: torch.Tensor, joints: torch.Tensor, parents: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """World transforms along the kinematic tree.

    Returns the posed joint locations (B, J, 3) and the skinning transforms (B, J, 4, 4) that move a rest-pose
    point rigidly with each joint.
    """
    b, j = joints.shape[:2]
    rel = joints.clone()
    rel[:, 1:] = joints[:, 1:] - joints[:, parents[1:]]
    local = torch.cat([rotations, rel[..., None]], -1)  # (B, J, 3, 4)
    bottom = torch.tensor([0, 0, 0, 1], dtype=joints.dtype, device=joints.device).expand(b, j, 1, 4)
    local = torch.cat([local, bottom], -2)
    chain = [local[:, 0]]
    for i in range(1, j):
        chain.append(chain[parents[i]] @ local[:, i])
    world = torch.stack(chain, 1)
    posed_joints = world[:, :, :3, 3]
    # Remove the rest location so that the transform applies to rest-pose coordinates.
    offset = (world[:, :, :3, :3] @ joints[..., None])[..., 0]
    skin = world.clone()
    skin[:, :, :3, 3] = posed_joints - offset
    return posed_joints, skin


def face_incidence(faces: torch.Tensor, num_vertices: int, dtype: torch.dtype) -> torch.Tensor:
    """Sparse (V, F) matrix with a one where a vertex belongs to a face: summing face normals onto vertices
    becomes one sparse product, several times faster than scattering them."""
    f = faces.shape[0]
    index = torch.stack([faces.reshape(-1), torch.arange(f, device=faces.device).repeat_interleave(3)])
    ones = torch.ones(3 * f, dtype=dtype, device=faces.device)
    return torch.sparse_coo_tensor(index, ones, (num_vertices, f), check_invariants=False).coalesce()


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor, incidence: torch.Tensor | None = None) -> torch.Tensor:
    """Area-weighted vertex normals of (B, V, 3) vertices."""
    b, v = vertices.shape[:2]
    if incidence is None:
        incidence = face_incidence(faces, v, vertices.dtype)
    by_vertex = vertices.transpose(0, 1)  # (V, B, 3): gathers whole rows
    p0, p1, p2 = (by_vertex[faces[:, k]] for k in range(3))
    face_n = torch.cross(p1 - p0, p2 - p0, dim=-1).reshape(faces.shape[0], -1)
    normals = (incidence @ face_n).reshape(v, b, 3).transpose(0, 1)
    return torch.nn.functional.normalize(normals, dim=-1)


def lbs(pose: torch.Tensor, betas: torch.Tensor, trans: torch.Tensor, v_template: torch.Tensor,
        shapedirs: torch.Tensor, posedirs: torch.Tensor | None, j_template: torch.Tensor, j_shapedirs: torch.Tensor,
        weights: torch.Tensor, parents: list[int], faces: torch.Tensor,
        incidence: torch.Tensor | None = None) -> BodyOutput:
    """SMPL: pose (B, 24, 3) axis-angle, betas (B, S), trans (B, 3) -> vertices, joints, rotations, normals.

    v = W(T + B_S(beta) + B_P(theta), J(beta), theta): shapedirs is (S, V*3); the rest joints J(beta) =
    J_regressor (T + B_S(beta)) are linear in beta, so they come precomputed as j_template (24, 3) and
    j_shapedirs (S, 72); posedirs is (207, V*3), or None for a model without pose correctives.
    """
    b = pose.shape[0]
    v_shaped = v_template + (betas @ shapedirs).view(b, -1, 3)
    rest_joints = j_template + (betas @ j_shapedirs).view(b, -1, 3)
    rotations = axis_angle_to_matrix(pose)
    if posedirs is not None:
        eye = torch.eye(3, dtype=pose.dtype, device=pose.device)
        feature = (rotations[:, 1:] - eye).reshape(b, -1)
        v_shaped = v_shaped + (feature @ posedirs).reshape(b, -1, 3)
    joints, skin = rigid_chain(rotations, rest_joints, parents)
    # Blend the 24 transforms per vertex as one matrix product, laid out (B, 12, V) so that applying them is
    # plain vector arithmetic rather than millions of tiny 3x4 products.
    blended = (skin[:, :, :3, :].reshape(b, -1, 12).transpose(1, 2) @ weights.T).view(b, 3, 4, -1)
    x, y, z = (v_shaped[..., k][:, None] for k in range(3))
    vertices = blended[:, :, 0] * x + blended[:, :, 1] * y + blended[:, :, 2] * z + blended[:, :, 3]
    vertices = vertices.transpose(1, 2) + trans[:, None]
    return BodyOutput(vertices, joints + trans[:, None], skin[:, :, :3, :3], faces, incidence)
