"""The driver's pieces that need no optimization run: the skinning of vertex sets, the LiDAR-to-head offset and input
checks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.errors import HiscError
from hisc4d.optim.driver import PersonInput, lidar_to_head
from hisc4d.optim.kinematics import HEAD, BodyKinematics, PerFrameSkin, root_rotation, skin_world


@pytest.fixture(scope="module")
def body() -> BodyModel:
    return BodyModel.load()


def test_vertex_sets_skinned_as_one_product_match_the_body_model(body):
    rng = np.random.default_rng(4)
    k, betas = 5, rng.normal(0, 0.5, 10)
    delta, initial = torch.as_tensor(rng.normal(0, 1, (k, 3))), torch.as_tensor(rng.normal(0, 1, (k, 3)))
    rotation = root_rotation(delta, root_rotation(initial, torch.eye(3, dtype=torch.float64).expand(k, 3, 3))).float()
    trans = torch.as_tensor(rng.normal(0, 1, (k, 3)), dtype=torch.float32)
    body_pose = torch.as_tensor(rng.normal(0, 0.3, (k, 69)), dtype=torch.float32)
    with torch.no_grad():
        root = torch.as_tensor(np.stack([_rotvec(r) for r in rotation.numpy()]), dtype=torch.float32)
        truth = body(torch.cat([root, body_pose], 1), torch.as_tensor(betas, dtype=torch.float32), trans)
    kin = BodyKinematics.of(body, betas, torch.device("cpu"))
    world = kin.world_transforms(kin.local_pose(body_pose), rotation, trans)
    shared = torch.arange(0, kin.v_shaped.shape[0], 17)
    assert torch.allclose(skin_world(world, kin.skin_matrix(shared)), truth.vertices[:, shared], atol=1e-5)
    normals = torch.nn.functional.normalize(skin_world(world, kin.normal_matrix(shared)), dim=-1)
    # blended rest normals, not recomputed from the posed faces: equal but where the random pose folds the skin
    assert (normals * truth.vertex_normals[:, shared]).sum(-1).median() > 0.999
    per_frame = torch.stack([torch.as_tensor(rng.choice(kin.v_shaped.shape[0], 40, replace=False)) for _ in range(k)])
    got = skin_world(world, PerFrameSkin.of(kin, per_frame))
    assert torch.allclose(got, truth.vertices.gather(1, per_frame[..., None].expand(-1, -1, 3)), atol=1e-5)


def _rotvec(matrix: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(matrix).as_rotvec()


def test_lidar_to_head_from_the_first_frame_matches_the_mount(body):
    rng = np.random.default_rng(2)
    pose = rng.normal(0, 0.2, (3, 72))
    trans = rng.normal(0, 1.0, (3, 3))
    betas = rng.normal(0, 0.5, 10)
    with torch.no_grad():
        o = body(torch.as_tensor(pose, dtype=torch.float32), torch.as_tensor(betas, dtype=torch.float32),
                 torch.as_tensor(trans, dtype=torch.float32))
    mount = np.array([0.0, 0.22, 0.03])  # the LiDAR in the head joint's frame
    lidar = np.tile(np.eye(4), (3, 1, 1))
    lidar[:, :3, 3] = o.joints[:, HEAD].numpy() + np.einsum("kij,j->ki", o.joint_rotations[:, HEAD].numpy(), mount)
    person = PersonInput("wearer", pose, trans, betas, lidar_T=lidar)
    kin = BodyKinematics.of(body, betas, torch.device("cpu"))
    assert np.allclose(lidar_to_head(kin, person, "cpu"), -mount, atol=1e-5)
    person.head_to_lidar = mount
    assert np.allclose(lidar_to_head(kin, person, "cpu"), -mount)


def test_inputs_are_checked():
    pose, trans = np.zeros((4, 72)), np.zeros((4, 3))
    with pytest.raises(HiscError, match="second: points given without viewer_T"):
        PersonInput("second", pose, trans, np.zeros(10), points=[np.zeros((0, 3))] * 4).check()
    with pytest.raises(HiscError, match="3 point frames for 4 frames"):
        PersonInput("second", pose, trans, np.zeros(10), points=[np.zeros((0, 3))] * 3,
                    viewer_T=np.tile(np.eye(4), (4, 1, 1))).check()
    with pytest.raises(HiscError, match=r"lidar_T must be \(4, 4, 4\)"):
        PersonInput("wearer", pose, trans, np.zeros(10), lidar_T=np.zeros((3, 4, 4))).check()
    with pytest.raises(HiscError, match="pose must be"):
        PersonInput("wearer", pose[:, :69], trans, np.zeros(10)).check()
