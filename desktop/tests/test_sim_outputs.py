"""What `hisc4d sim` writes besides the scan: the BVH files (read by an independent parser and matched against the
PN Studio stream of the same suit), a capture without the pcap, and `hisc4d sim-render`."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

import bvh as independent  # test-only dependency: an unrelated pure-Python BVH parser
from hisc4d.body.layer import BodyModel
from hisc4d.cli.main import main
from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.mocap.bvh import read_bvh
from hisc4d.mocap.pns_datagram import decode_datagram
from hisc4d.msgs import mocap_datagram_t
from hisc4d.viz.sim import SECOND_POINTS, load_views, pick_frames, render_view

DURATION_S = 20.0  # a short gym capture that holds the whole protocol


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim_outputs")
    (out / "ouster.pcap").write_bytes(b"left by an earlier run")
    assert main(["sim", "--scene", "gym", "--duration", str(DURATION_S), "--seed", "0", "-o", str(out),
                 "--no-progress", "--no-pcap"]) == 0
    return out


def test_no_pcap_leaves_the_log_alone_carrying_the_capture(capture):
    assert not (capture / "ouster.pcap").exists()  # the stale one went too
    gt = np.load(capture / "gt.npz")
    lidar = sum(1 for ev in LcmLogReader(capture / "capture.lcm") if ev.channel == "OUSTER_LIDAR")
    assert lidar == len(gt["frame_id"]) * 64  # 1024 columns, 16 a packet
    for who in ("second", "wearer"):
        counts, pixels = gt[f"{who}_visible_counts"], gt[f"{who}_visible_pixels"]
        assert len(counts) == len(gt["frame_id"]) and counts.sum() == len(pixels)
        assert pixels.min(initial=0) >= 0 and pixels.max(initial=0) < 128 * 1024
    assert gt["wearer_visible_counts"].sum() > 0  # the wearer's shoulders are in view


def _datagrams(path, name: str) -> tuple[np.ndarray, np.ndarray]:
    index, values = [], []
    for ev in LcmLogReader(path):
        if ev.channel == "MOCAP":
            m = mocap_datagram_t.decode(ev.data)
            if m.avatar_name == name:
                index.append(m.frame_index)
                values.append(decode_datagram(m.data).values)
    return np.array(index, np.int64), np.array(values, np.float64)


@pytest.mark.parametrize("name", ["wearer", "second"])
def test_bvh_files_read_the_same_in_an_independent_parser_and_match_the_stream(capture, name):
    path = capture / f"{name}.bvh"
    ours = read_bvh(path)
    other = independent.Bvh(path.read_text())
    names = other.get_joints_names()
    assert len(names) == 59 and names == ours.names and names[0] == "Hips"
    assert other.nframes == ours.frame_count and abs(other.frame_time - 0.01) < 1e-9
    assert abs(other.nframes - 100 * DURATION_S) <= 200  # the suit's own clock runs a little apart
    for j in ours.joints:
        assert tuple(other.joint_channels(j.name)) == j.channels
        assert np.allclose(other.joint_offset(j.name), j.offset, atol=5e-4)
    motion = np.array(other.frames, np.float64)
    assert motion.shape == (ours.frame_count, sum(len(j.channels) for j in ours.joints))
    assert np.array_equal(motion, ours.motion)
    # The file and the broadcast come from the same suit: frame n of the stream is row n - first of the file.
    index, values = _datagrams(capture / "capture.lcm", name)
    assert 0.9 * len(motion) < len(index) <= len(motion)  # a few frames dropped on the way, none in the file
    first_row = int(np.argmin(np.abs(motion - values[0]).max(axis=1)))
    rows = (index - index[0]) % (1 << 32) + first_row  # the suit counter is a u32 that may wrap
    assert rows.max() < len(motion)
    np.testing.assert_allclose(motion[rows], values, rtol=1e-6, atol=2e-6)  # "%f" of the float32 values


def test_sim_render_draws_the_scan_and_both_bodies(capture, tmp_path):
    png = tmp_path / "scan.png"
    assert main(["sim-render", str(capture), "--frames", "2", "-o", str(png)]) == 0
    assert Image.open(png).size[0] > 1000
    gt = np.load(capture / "gt.npz")
    picked = pick_frames(gt, 2)
    counts = gt["second_visible_counts"]
    half = len(counts) // 2
    assert picked == [int(np.argmax(counts[:half])), half + int(np.argmax(counts[half:]))]
    body = BodyModel.load(dtype=torch.float32)
    (view,) = load_views(capture, [picked[0]], body)
    assert view.second.sum() == counts[picked[0]] > 0  # every return on the second person, as gt.npz lists them
    image, info = render_view(view, body.faces.numpy(), 640, 480)
    magenta = np.all(np.isclose(image, SECOND_POINTS), axis=-1)
    assert info["second"] > 0 and magenta.sum() > 50  # the second person's points are seen, not hidden


def test_sim_render_refuses_a_folder_that_is_not_a_capture(tmp_path, capsys):
    assert main(["sim-render", str(tmp_path), "-o", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gt.npz" in err[0]
    assert main(["sim-render", str(tmp_path), "--frames", "0", "-o", str(tmp_path / "x.png")]) == 2
