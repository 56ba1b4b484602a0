"""BVH to SMPL and back: bones point where the BVH bones point, and SMPL's joints survive the round trip."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from hisc4d.body.layer import BodyModel
from hisc4d.body.model_file import JOINT_NAMES, PARENTS
from hisc4d.cli.main import main
from hisc4d.mocap.bvh import Bvh, forward_kinematics, read_bvh
from hisc4d.mocap.smpl_convert import BONE_CHILD, bvh_to_smpl, detect_skeleton, smpl_rest_joints_of, smpl_to_bvh
from hisc4d.paths import shared_data_dir

MOCAP = shared_data_dir() / "mocap"
FILES = sorted(p.name for p in MOCAP.glob("*.bvh"))


@pytest.fixture(scope="module")
def body():
    return BodyModel.load(dtype=torch.float64)


def without_displacement(bvh: Bvh) -> Bvh:
    """The same motion with every non-root position channel set to the joint's OFFSET (PN's displacement mode
    streams bone translations that SMPL, a rigid skeleton, cannot hold)."""
    out = copy.deepcopy(bvh)
    col = 0
    for j in out.joints:
        for c in j.channels:
            if c.endswith("position") and j.parent >= 0:
                out.motion[:, col] = j.offset["XYZ".index(c[0])]
            col += 1
    return out


def test_every_shared_bvh_has_a_skeleton_map():
    assert {detect_skeleton(read_bvh(MOCAP / f)).name for f in FILES} >= {"axis_neuron", "cmu_3dsmax",
                                                                           "cmu_motionbuilder", "100style", "daz"}


@pytest.mark.parametrize("name", FILES)
def test_smpl_bones_point_where_the_bvh_bones_point(name, body):
    bvh = without_displacement(read_bvh(MOCAP / name))
    skeleton = detect_skeleton(bvh)
    rest = smpl_rest_joints_of(body.model)
    motion = bvh_to_smpl(bvh, rest, skeleton)
    assert motion.poses.shape == (bvh.frame_count, 72) and np.isfinite(motion.poses).all()
    frames = slice(0, bvh.frame_count, max(1, bvh.frame_count // 40))
    out = body(torch.as_tensor(motion.poses[frames]), trans=torch.as_tensor(motion.trans[frames]))
    joints = out.joints.numpy()
    src = forward_kinematics(bvh, frames, scale=motion.scale).positions
    checked = 0
    for k, name_k in enumerate(JOINT_NAMES):
        child = BONE_CHILD.get(name_k)
        if k == 0 or child is None or child not in skeleton.smpl_to_source or name_k not in skeleton.smpl_to_source:
            continue
        s_k, s_c = bvh.index(skeleton.smpl_to_source[name_k]), bvh.index(skeleton.smpl_to_source[child])
        if bvh.joints[s_c].parent != s_k or np.linalg.norm(bvh.joints[s_c].offset) < 1e-6:
            continue  # a folded chain: its bone is not one BVH bone
        c = JOINT_NAMES.index(child)
        smpl_dir = joints[:, c] - joints[:, k]
        bvh_dir = src[:, s_c] - src[:, s_k]
        # Both live in their own world frames, which differ by the fixed rest alignment: compare the angles
        # between consecutive bones instead of the bones themselves.
        smpl_dir /= np.linalg.norm(smpl_dir, axis=1, keepdims=True)
        bvh_dir /= np.linalg.norm(bvh_dir, axis=1, keepdims=True)
        assert np.all(np.abs(np.einsum("fa,fa->f", smpl_dir[1:], smpl_dir[:-1])
                             - np.einsum("fa,fa->f", bvh_dir[1:], bvh_dir[:-1])) < 1e-6), name_k
        checked += 1
    assert checked >= 8


@pytest.mark.parametrize("name", FILES)
def test_round_trip_keeps_every_mapped_global_rotation(name, body):
    bvh = read_bvh(MOCAP / name)
    skeleton = detect_skeleton(bvh)
    rest = smpl_rest_joints_of(body.model)
    motion = bvh_to_smpl(bvh, rest, skeleton)
    back = smpl_to_bvh(motion.poses, motion.trans, bvh, rest, skeleton)
    a, b = forward_kinematics(bvh), forward_kinematics(back)
    for joint in skeleton.smpl_to_source.values():
        i = bvh.index(joint)
        assert np.abs(a.rotations[:, i] - b.rotations[:, i]).max() < 1e-9, joint
    root = bvh.index(skeleton.smpl_to_source["pelvis"])
    assert np.abs(a.positions[:, root] - b.positions[:, root]).max() * motion.scale < 1e-9


def test_axis_neuron_round_trip_within_a_millimetre(body):
    """What SMPL can hold survives exactly: the real Axis Neuron frames with the rotations of the joints SMPL has
    no counterpart for (the fourth spine joint, the fingers) and the displacement channels held at rest."""
    bvh = without_displacement(read_bvh(MOCAP / "axis_neuron_2frames.bvh"))
    skeleton = detect_skeleton(bvh)
    driven = {bvh.index(j) for j in skeleton.smpl_to_source.values()}
    col = 0
    for i, j in enumerate(bvh.joints):
        for c in j.channels:
            if c.endswith("rotation") and i not in driven:
                bvh.motion[:, col] = 0.0
            col += 1
    rest = smpl_rest_joints_of(body.model)
    motion = bvh_to_smpl(bvh, rest, skeleton)
    back = smpl_to_bvh(motion.poses, motion.trans, bvh, rest, skeleton)
    err = np.linalg.norm(forward_kinematics(bvh).positions - forward_kinematics(back).positions, axis=-1)
    assert err.max() * motion.scale < 1e-3


def test_rest_pose_converts_to_the_bvh_posture(body):
    """The BVH's own rest pose becomes an SMPL pose whose limbs lie along the BVH's rest bones (a T-pose)."""
    bvh = read_bvh(MOCAP / "axis_neuron_2frames.bvh")
    rest_bvh = Bvh(bvh.joints, bvh.frame_time, np.zeros((1, bvh.channel_count)), bvh.path)
    col = 0
    for j in rest_bvh.joints:
        for c in j.channels:
            if c.endswith("position"):
                rest_bvh.motion[0, col] = j.offset["XYZ".index(c[0])]
            col += 1
    motion = bvh_to_smpl(rest_bvh, smpl_rest_joints_of(body.model))
    joints = body(torch.as_tensor(motion.poses)).joints[0].numpy()
    arm = joints[JOINT_NAMES.index("left_wrist")] - joints[JOINT_NAMES.index("left_shoulder")]
    assert np.degrees(np.arccos(arm[0] / np.linalg.norm(arm))) < 2.0  # along +X, the body's left
    leg = joints[JOINT_NAMES.index("left_ankle")] - joints[JOINT_NAMES.index("left_hip")]
    assert np.degrees(np.arccos(-leg[1] / np.linalg.norm(leg))) < 5.0  # straight down
    assert PARENTS[JOINT_NAMES.index("left_wrist")] == JOINT_NAMES.index("left_elbow")


def test_convert_cli_writes_amass_npz(tmp_path):
    out = tmp_path / "walk.npz"
    assert main(["mocap", "convert", str(MOCAP / "walk_100style_neutral_fw.bvh"), "-o", str(out)]) == 0
    z = np.load(out)
    assert z["poses"].shape == (1200, 72) and z["trans"].shape == (1200, 3) and z["betas"].shape == (10,)
    assert float(z["mocap_framerate"]) == pytest.approx(60.0, rel=1e-3)
    assert str(z["gender"]) == "neutral"
    speed = np.linalg.norm(np.diff(z["trans"][:, [0, 2]], axis=0), axis=1).sum() / (1200 / 60.0)
    assert 0.5 < speed < 1.5  # the data README: normal walking at about 0.9 m/s


def test_convert_cli_refuses_what_it_cannot_read(tmp_path, capsys):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    assert main(["mocap", "convert", str(bad), "-o", str(tmp_path / "o.npz")]) == 2
    assert "bad.bvh" in capsys.readouterr().err
    assert main(["mocap", "convert", str(MOCAP / "cmu_131_03.bvh"), "-o", str(tmp_path / "o.npz"),
                 "--skeleton", "nope"]) == 2
