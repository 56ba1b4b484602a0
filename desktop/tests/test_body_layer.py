"""The SMPL layer against smplx (the test oracle) on synthetic files in the official layout."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.body.lbs import axis_angle_to_matrix
from hisc4d.body.model_file import read_model_file
from hisc4d.errors import HiscError
from synthetic_smpl import synthetic_smpl, write_pkl_with_chumpy

smplx = pytest.importorskip("smplx")  # test-only oracle


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("smpl")
    data = synthetic_smpl(seed=3, n_vertices=6890)  # smplx picks extra joints by SMPL vertex index
    np.savez(d / "SMPL_NEUTRAL.npz", **data)
    with open(d / "oracle.pkl", "wb") as fh:  # smplx reads plain pickles only
        pickle.dump(data, fh)
    write_pkl_with_chumpy(data, d / "basicModel_f_lbs_10_207_0_v1.0.0.pkl")
    return d, data


def _random_inputs(b, dtype, seed=1):
    g = torch.Generator().manual_seed(seed)
    pose = torch.randn(b, 72, generator=g, dtype=dtype) * 0.5
    betas = torch.randn(b, 10, generator=g, dtype=dtype)
    trans = torch.randn(b, 3, generator=g, dtype=dtype)
    return pose, betas, trans


@pytest.mark.parametrize("dtype, tol", [(torch.float64, 1e-6), (torch.float32, 1e-5)])
def test_matches_smplx(model_files, dtype, tol):
    d, _ = model_files
    ours = BodyModel.load(d / "SMPL_NEUTRAL.npz", dtype=dtype)
    ref = smplx.SMPL(model_path=str(d / "oracle.pkl"), dtype=dtype)
    pose, betas, trans = _random_inputs(16, dtype)
    out = ours(pose, betas, trans)
    with torch.no_grad():
        r = ref(betas=betas, global_orient=pose[:, :3], body_pose=pose[:, 3:], transl=trans)
    assert (out.vertices - r.vertices).abs().max() < tol
    assert (out.joints - r.joints[:, :24]).abs().max() < tol


def test_pkl_with_chumpy_loads_like_npz(model_files):
    d, data = model_files
    pkl = read_model_file(d / "basicModel_f_lbs_10_207_0_v1.0.0.pkl")
    npz = read_model_file(d / "SMPL_NEUTRAL.npz")
    assert pkl.gender == "female" and npz.gender == "neutral"
    for key in ("v_template", "shapedirs", "j_regressor", "weights"):
        assert np.array_equal(getattr(pkl, key), getattr(npz, key)), key
    assert "chumpy" not in __import__("sys").modules


def test_global_rotations_compose_along_the_chain(model_files):
    d, _ = model_files
    m = BodyModel.load(d / "SMPL_NEUTRAL.npz", dtype=torch.float64)
    pose, betas, trans = _random_inputs(4, torch.float64)
    out = m(pose, betas, trans)
    local = axis_angle_to_matrix(pose.reshape(4, 24, 3))
    head_chain = [0, 3, 6, 9, 12, 15]
    want = local[:, 0]
    for j in head_chain[1:]:
        want = want @ local[:, j]
    assert torch.allclose(out.joint_rotations[:, 15], want, atol=1e-12)


def test_gradients_flow_and_zero_pose_is_rest(model_files):
    d, data = model_files
    m = BodyModel.load(d / "SMPL_NEUTRAL.npz", dtype=torch.float64)
    pose = torch.zeros(2, 72, dtype=torch.float64, requires_grad=True)
    out = m(pose)
    assert torch.allclose(out.vertices[0], torch.as_tensor(data["v_template"]), atol=1e-12)
    out.vertices.sum().backward()
    assert torch.isfinite(pose.grad).all()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_matches_cpu(model_files):
    d, _ = model_files
    cpu = BodyModel.load(d / "SMPL_NEUTRAL.npz", dtype=torch.float64)
    gpu = BodyModel.load(d / "SMPL_NEUTRAL.npz", dtype=torch.float64, device="cuda")
    pose, betas, trans = _random_inputs(8, torch.float64)
    a = cpu(pose, betas, trans).vertices
    b = gpu(pose.cuda(), betas.cuda(), trans.cuda()).vertices.cpu()
    assert (a - b).abs().max() < 1e-9


def test_broken_model_files_name_the_problem(tmp_path, model_files):
    _, data = model_files
    bad = dict(data)
    del bad["weights"]
    np.savez(tmp_path / "a.npz", **bad)
    with pytest.raises(HiscError, match=r"a\.npz: weights: missing"):
        read_model_file(tmp_path / "a.npz")
    bad = dict(data, J_regressor=data["J_regressor"][:20])
    np.savez(tmp_path / "b.npz", **bad)
    with pytest.raises(HiscError, match=r"b\.npz: J_regressor: shape"):
        read_model_file(tmp_path / "b.npz")
    (tmp_path / "c.pkl").write_bytes(b"not a pickle")
    with pytest.raises(HiscError, match=r"c\.pkl: not a readable SMPL pickle"):
        read_model_file(tmp_path / "c.pkl")


def test_vertex_normals_point_outward_and_match_a_direct_sum():
    m = BodyModel.load(dtype=torch.float64)
    pose = torch.zeros(1, 72, dtype=torch.float64)
    out = m(pose)
    n = out.vertex_normals[0]
    v, f = out.vertices[0], m.faces
    face_n = torch.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]], dim=-1)
    direct = torch.zeros_like(v)
    for k in range(3):
        direct.index_add_(0, f[:, k], face_n)
    assert torch.allclose(n, torch.nn.functional.normalize(direct, dim=-1), atol=1e-12)
    # Outward on a closed body: moving a little along the normal leaves the body (sampled on the torso's front).
    front = m.regions.parts["torso"][(v[m.regions.parts["torso"], 2] > 0.08).numpy()]
    assert (n[front, 2] > 0).float().mean() > 0.9
