"""One person's shaped body for the optimizer: the kinematic chain with the root held at identity, skinning of
chosen vertices only, and the rigid placement by the global rotation and translation.

Splitting the root off lets stages 1 and 2 (translation, global rotation) skin the body once per stage and move it
rigidly at every iteration; only stage 3 pays for skinning at every iteration.
"""

from __future__ import annotations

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

    def skin_points(self, local: LocalPose, index: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Skinned positions and normals (K, N, 3) of vertices `index`: (N,) for every frame or (K, N) per frame."""
        w = self.weights[index]
        if index.ndim == 1:
            blended = torch.matmul(w, local.skin)  # (K, N, 12)
        else:
            blended = torch.bmm(w, local.skin)
        blended = blended.view(*blended.shape[:2], 3, 4)
        rest, normal = self.v_shaped[index], self.rest_normals[index]
        if index.ndim == 1:
            rest, normal = rest.expand(blended.shape[0], -1, -1), normal.expand(blended.shape[0], -1, -1)
        rot = blended[..., :3]
        x = (rot * rest[:, :, None, :]).sum(-1) + blended[..., 3]
        n = torch.nn.functional.normalize((rot * normal[:, :, None, :]).sum(-1), dim=-1)
        return x, n


def root_rotation(delta: torch.Tensor, initial: torch.Tensor) -> torch.Tensor:
    """R = exp(delta) R_init: the global rotation as a world-frame correction of the initial one (no axis-angle
    wrap at 180 degrees, where world placements folded into pose[:3] often are)."""
    return axis_angle_to_matrix(delta) @ initial


def place(x_local: torch.Tensor, rotation: torch.Tensor, trans: torch.Tensor, pelvis: torch.Tensor) -> torch.Tensor:
    """World positions (K, N, 3): SMPL turns the body about its rest pelvis, then translates it."""
    return torch.einsum("kij,knj->kni", rotation, x_local - pelvis) + pelvis + trans[:, None]


def turn(n_local: torch.Tensor, rotation: torch.Tensor) -> torch.Tensor:
    return torch.einsum("kij,knj->kni", rotation, n_local)
