"""The open body model that ships with hisc4d: closed, plausible, and well-behaved when a real walk drives it."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.body.model_file import OPEN_MODEL, read_model_file
from hisc4d.mocap.bvh import read_bvh
from hisc4d.mocap.smpl_convert import bvh_to_smpl, smpl_rest_joints_of
from hisc4d.paths import REPO_ROOT, shared_data_dir


def test_mesh_is_closed_and_consistently_wound():
    m = read_model_file(OPEN_MODEL)
    f = m.faces
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    # Closed and oriented: every directed edge once, and its reverse once.
    keys = directed[:, 0] * len(m.v_template) + directed[:, 1]
    rev = directed[:, 1] * len(m.v_template) + directed[:, 0]
    assert len(np.unique(keys)) == len(keys)
    assert np.array_equal(np.sort(keys), np.sort(rev))
    v = m.v_template[f]
    volume = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6
    assert 0.04 < volume < 0.12  # m^3, outward normals: an adult of 40-120 kg
    assert len(m.v_template) >= 5000 and m.shapedirs.shape[2] >= 10
    assert "Apache" in m.licence and "anny" in m.provenance


def test_model_checks_pass():
    """The full checks of docs/body-model.md: watertight, no self-intersection at rest, human proportions over
    the shape space, no inverted faces in walking poses."""
    run = subprocess.run([sys.executable, str(REPO_ROOT / "desktop" / "tools" / "check_open_body_model.py"),
                          "--no-image"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-2000:]
    assert "0 failed" in run.stdout


def test_a_real_walk_skins_without_inverted_faces():
    body = BodyModel.load(dtype=torch.float64)
    bvh = read_bvh(shared_data_dir() / "mocap" / "walk_100style_neutral_fw.bvh")
    motion = bvh_to_smpl(bvh, smpl_rest_joints_of(body.model))
    frames = np.arange(0, bvh.frame_count, 20)
    out = body(torch.as_tensor(motion.poses[frames]), trans=torch.as_tensor(motion.trans[frames]))
    f = body.faces
    rest = body.v_template[f]
    n_rest = torch.cross(rest[:, 1] - rest[:, 0], rest[:, 2] - rest[:, 0], dim=-1)
    tri = out.vertices[:, f]
    n_posed = torch.cross(tri[:, :, 1] - tri[:, :, 0], tri[:, :, 2] - tri[:, :, 0], dim=-1)
    # A face flipped against the skin around it: its normal opposes the mean normal of its vertices.
    vn = out.vertex_normals[:, f].mean(2)
    flipped = (torch.einsum("bfc,bfc->bf", n_posed, vn) < 0).double().mean(1)
    assert flipped.max() < 1e-3
    assert torch.isfinite(n_rest).all()
    # No collapsed joint: every bone keeps its rest length (rigid skinning of the skeleton itself).
    j = out.joints.numpy()
    rest_j = smpl_rest_joints_of(body.model)
    parents = body.parents
    for k in range(1, 24):
        length = np.linalg.norm(j[:, k] - j[:, parents[k]], axis=1)
        assert np.allclose(length, np.linalg.norm(rest_j[k] - rest_j[parents[k]]), atol=1e-9)


def test_regions_and_feet_are_where_they_belong():
    body = BodyModel.load(dtype=torch.float64)
    v = body.v_template.numpy()
    r = body.regions
    assert set(r.parts) == {"torso", "head", "left_arm", "right_arm", "left_hand", "right_hand", "left_leg",
                            "right_leg", "left_foot", "right_foot"}
    assert sum(len(p) for p in r.parts.values()) == len(v)
    assert v[r.parts["head"], 1].mean() > v[r.parts["torso"], 1].mean() > v[r.parts["left_leg"], 1].mean()
    assert v[r.parts["left_hand"], 0].mean() > 0.5 and v[r.parts["right_hand"], 0].mean() < -0.5  # left is +X
    for side, sign in (("left", 1), ("right", -1)):
        heel, toe = v[r.heel[side]], v[r.toe[side]]
        assert len(heel) >= 10 and len(toe) >= 10
        assert heel[:, 2].mean() < toe[:, 2].mean() - 0.1  # the heel is behind the toes
        sole = v[r.parts[f"{side}_foot"], 1].min()
        assert heel[:, 1].max() < sole + 0.031 and toe[:, 1].max() < sole + 0.031
        assert np.all(np.sign(heel[:, 0]) == sign)


def test_body_info_names_the_model(capsys):
    from hisc4d.cli.main import main

    assert main(["body", "info"]) == 0
    out = capsys.readouterr().out
    assert "open_body_model.npz" in out and "13,348" in out and "left_shoulder" in out
