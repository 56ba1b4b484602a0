"""BVH files: every shared mocap file loads as the data README describes it, an independent reader (the PyPI `bvh`
package) reads the same channels, forward kinematics is sane on real motion, the writer reproduces Axis Neuron's
own file byte for byte and round trips every file, and damaged files give one line naming the file and line."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bvh as independent  # test-only dependency: an unrelated pure-Python BVH parser
from hisc4d.errors import HiscError
from hisc4d.mocap.bvh import format_bvh, forward_kinematics, parse_bvh, read_bvh, write_bvh

CMU_UNIT_M = 2.54 / 0.45 / 100  # CMU's BVH unit: 1/0.45 inch
# name: joints, frames, frame rate (shared/data/README.md), metres per file unit (None: rescale by own height)
FILES = {
    "axis_neuron_2frames.bvh": (59, 2, 125.0, 0.01),
    "cmu_131_03.bvh": (31, 1102, 120.0, CMU_UNIT_M),
    "walk_100style_neutral_fw.bvh": (23, 1200, 60.0, 0.01),
    "run_100style_neutral_fr.bvh": (23, 1200, 60.0, 0.01),
    "jump_cmu_49_03.bvh": (31, 1505, 120.0, CMU_UNIT_M),
    "jump_cmu_02_04.bvh": (31, 484, 120.0, CMU_UNIT_M),
    "basketball_cmu_06_14.bvh": (31, 480, 120.0, CMU_UNIT_M),
    "run_cmu_02_03.bvh": (31, 174, 120.0, CMU_UNIT_M),
    "walk_cmu_09_12_navigate.bvh": (31, 1919, 120.0, CMU_UNIT_M),
    "pair_salsa_cmu_60_10_scaled.bvh": (43, 1197, 120.0, None),
    "pair_salsa_cmu_61_10_scaled.bvh": (43, 1197, 120.0, None),
}


@pytest.fixture(scope="module")
def mocap_dir(shared_data):
    return shared_data / "mocap"


@pytest.fixture(scope="module")
def loaded(mocap_dir):
    return {name: read_bvh(mocap_dir / name) for name in FILES}


@pytest.fixture(scope="module")
def poses(loaded):
    return {name: forward_kinematics(b) for name, b in loaded.items()}


def test_every_shared_file_is_covered(mocap_dir):
    assert set(FILES) == {p.name for p in mocap_dir.glob("*.bvh")}


@pytest.mark.parametrize("name", FILES)
def test_file_loads_as_the_readme_says(loaded, name):
    joints, frames, rate, _ = FILES[name]
    b = loaded[name]
    assert len(b.joints) == joints and b.frame_count == frames
    assert b.frame_rate == pytest.approx(rate, abs=0.01)
    assert b.motion.shape == (frames, b.channel_count) and np.isfinite(b.motion).all()
    assert b.parents[0] == -1 and (b.parents[1:] >= 0).all() and (b.parents[1:] < np.arange(1, joints)).all()


def test_axis_neuron_skeleton(loaded):
    b = loaded["axis_neuron_2frames.bvh"]
    assert b.names[:8] == ["Hips", "RightUpLeg", "RightLeg", "RightFoot", "LeftUpLeg", "LeftLeg", "LeftFoot",
                           "Spine"]
    assert all(j.channels == ("Xposition", "Yposition", "Zposition", "Yrotation", "Xrotation", "Zrotation")
               for j in b.joints)
    assert b.channel_count == 354 and b.joints[0].offset.tolist() == [0.0, 106.864, 0.0]
    assert b.channels("Hips")[0].tolist() == [-8.964398, 108.673515, 16.348038, -10.676419, -5.120858, -1.091372]


@pytest.mark.parametrize("name", FILES)
def test_independent_reader_agrees(mocap_dir, loaded, name):
    # bvh 0.3 drops a last line without a newline (as the Axis sample's): give it one.
    other = independent.Bvh((mocap_dir / name).read_text() + "\n")
    b = loaded[name]
    assert other.get_joints_names() == b.names
    for j in b.joints:
        assert other.joint_offset(j.name) == tuple(j.offset)
        assert tuple(other.joint_channels(j.name)) == j.channels
    assert other.nframes == b.frame_count and other.frame_time == b.frame_time
    assert np.array_equal(np.array(other.frames, dtype=np.float64), b.motion)


@pytest.mark.parametrize("name", FILES)
def test_bone_lengths_stay_constant(loaded, poses, name):
    b, pose = loaded[name], poses[name]
    p = pose.positions
    length = np.linalg.norm(p[:, 1:] - p[:, b.parents[1:]], axis=-1)
    spread = length.max(axis=0) - length.min(axis=0)
    translated = np.array([any(c.endswith("position") for c in j.channels) for j in b.joints[1:]])
    scale = np.abs(b.offsets).max()
    assert (spread[~translated] <= 1e-9 * scale).all()
    # Axis Neuron sends every joint's position too: its bones stretch a little, by less than 2 mm here.
    assert (spread[translated] <= 0.2).all()
    rest = np.linalg.norm(b.offsets[1:], axis=-1)
    assert np.allclose(length[0, ~translated], rest[~translated])


@pytest.mark.parametrize("name", FILES)
def test_hips_height_and_y_up(loaded, poses, name):
    b, pose = loaded[name], poses[name]
    _, _, _, unit = FILES[name]
    everything = np.concatenate([pose.positions, pose.end_sites], axis=1)[..., 1]
    ground = everything.min(axis=1)
    height = np.median(everything.max(axis=1) - ground)
    hips = np.median(pose.positions[:, 0, 1] - ground)
    assert 0.45 <= hips / height <= 0.7  # hips at about half the body's height, whatever the unit
    if unit is not None:
        assert 0.8 <= hips * unit <= 1.15  # metres
    head = next(i for i, n in enumerate(b.names) if n.lower() == "head")
    assert (pose.positions[:, head, 1] > pose.positions[:, 0, 1]).mean() >= 0.99  # Y is up


def test_axis_frame0_hips_rotation_is_yxz_intrinsic(loaded, poses):
    b, pose = loaded["axis_neuron_2frames.bvh"], poses["axis_neuron_2frames.bvh"]
    hips = b.channels("Hips")
    assert np.array_equal(pose.positions[:, 0], hips[:, :3])
    y, x, z = (Rotation.from_rotvec(np.outer(hips[:, k], axis), degrees=True).as_matrix()
               for k, axis in ((3, [0, 1, 0]), (4, [1, 0, 0]), (5, [0, 0, 1])))
    assert np.allclose(pose.rotations[:, 0], y @ x @ z, atol=1e-12)


SMALL = """HIERARCHY
ROOT A
{
  OFFSET 1 2 3
  CHANNELS 4 Zrotation Yposition Xrotation Xposition
  JOINT B
  {
    OFFSET 0 10 0
    CHANNELS 1 Zrotation
    End Site
    {
      OFFSET 5 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
0 0 0 0 0
90 7 0 -4 90
"""


def test_fk_conventions_on_a_small_skeleton():
    b = parse_bvh(SMALL)
    pose = forward_kinematics(b, scale=2.0)
    # Frame 0: the position channels (0) replace OFFSET x and y; z keeps the OFFSET's 3.
    assert np.allclose(pose.positions[0], [[0, 0, 6], [0, 20, 6]])
    assert np.allclose(pose.end_sites[0], [[10, 20, 6]]) and pose.end_site_joints.tolist() == [1]
    # Frame 1: root at (x=-4, y=7, z=offset 3), R = Rz(90) Rx(0); B's offset (0,10,0) turns to (-10,0,0).
    assert np.allclose(pose.positions[1], [[-8, 14, 6], [-28, 14, 6]])
    # B turns a further 90 degrees about Z: its End Site (5,0,0) points along -x.
    assert np.allclose(pose.end_sites[1], [[-38, 14, 6]])
    assert np.allclose(pose.rotations[1, 1], Rotation.from_euler("z", 180, degrees=True).as_matrix())
    assert forward_kinematics(b, frames=slice(1, 2)).positions.shape == (1, 2, 3)


def test_writer_reproduces_the_axis_neuron_file(mocap_dir, loaded):
    original = (mocap_dir / "axis_neuron_2frames.bvh").read_text()
    assert format_bvh(loaded["axis_neuron_2frames.bvh"]) == original + "\n"  # the sample lacks a final newline


@pytest.mark.parametrize("name", FILES)
def test_write_read_round_trip(loaded, tmp_path, name):
    b = loaded[name]
    path = tmp_path / name
    write_bvh(b, path, offset_decimals=None, motion_decimals=None)  # exact; cmu_131_03 has 14-decimal values
    again = read_bvh(path)
    assert again.names == b.names and np.array_equal(again.parents, b.parents)
    assert np.array_equal(again.offsets, b.offsets)
    assert [j.channels for j in again.joints] == [j.channels for j in b.joints]
    assert [None if j.end_site is None else j.end_site.tolist() for j in again.joints] == \
           [None if j.end_site is None else j.end_site.tolist() for j in b.joints]
    assert again.frame_time == b.frame_time and np.array_equal(again.motion, b.motion)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("0 0 0 0 0\n", "0 0 0 0\n"), "line 19: 4 values, the hierarchy has 5 channels"),
    (lambda t: t.replace("90 7 0 -4 90", "90 7 x -4 90"), "line 20: 'x' is not a number"),
    (lambda t: t.replace("Frames: 2", "Frames: 3"), "line 20: 'Frames: 3' (line 17) but 2 frame lines"),
    (lambda t: t.replace("Xrotation Xposition", "Wrotation Xposition"),
     "line 5: joint 'A': channels Zrotation Yposition Wrotation Xposition: unknown 'Wrotation'"),
    (lambda t: t.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"), "line 8: OFFSET y: 'ten' is not a number"),
    (lambda t: t.replace("MOTION", "MOTIONS"), "line 20: no MOTION section"),
    (lambda t: t.replace("  }\n}\nMOTION", "MOTION"), "line 13: joint 'B' (line 6) is not closed"),
    (lambda t: t.replace("JOINT B", "JOINT A"), "joint name 'A' is used twice"),
    (lambda t: t.replace("Frame Time: 0.5", "Frame Time: 0"), "line 18: 'Frame Time:' needs one positive"),
    (lambda t: t.replace("HIERARCHY", "HIERARCHIE"), "line 1: expected 'HIERARCHY', found 'HIERARCHIE'"),
])
def test_damaged_files_name_file_and_line(tmp_path, edit, message):
    path = tmp_path / "bad.bvh"
    path.write_text(edit(SMALL))
    with pytest.raises(HiscError) as e:
        read_bvh(path)
    assert str(e.value).startswith(f"{path}: ") and message in str(e.value)
    assert "\n" not in str(e.value)


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(HiscError, match="nope.bvh: cannot be read"):
        read_bvh(tmp_path / "nope.bvh")
