"""The numpy decoder reproduces ouster-sdk's decodes of the shared real recordings."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from hisc4d.cli.main import main
from hisc4d.io.ouster.source import decode
from hisc4d.paths import COMMON_DIR

REFERENCES = {
    "OS-0-32-U1_v2.2.0_1024x10": "OS-0-32-U1_v2.2.0_1024x10.json",
    "OS-1-128_v2.3.0_1024x10_lb_n3": "OS-1-128_v2.3.0_1024x10.json",
    "OS-1-32-G_v2.1.1_1024x10": "OS-1-32-G_v2.1.1_1024x10.json",
    "crc_test": "crc_test.json",
    "imu_zm_no_lidar": "imu_zm_no_lidar_0.json",
    "shot_limiting_test": "shot_limiting_test.json",
}
EXACT = ("frame_id", "range", "timestamp", "measurement_id", "status", "imu_ts", "imu_accel", "imu_gyro")


def test_every_reference_is_covered(ouster_dir):
    assert sorted(p.stem for p in (ouster_dir / "reference").glob("*.npz")) == sorted(REFERENCES)


@pytest.mark.parametrize("name", sorted(REFERENCES))
def test_dump_reproduces_reference(name, ouster_dir, tmp_path):
    out = tmp_path / "out.npz"
    pcaps = ouster_dir / "pcaps"
    rc = main(["ouster", "dump", str(pcaps / f"{name}.pcap"), "--meta", str(pcaps / REFERENCES[name]),
               "-o", str(out), "--no-progress"])
    assert rc == 0
    got, ref = np.load(out), np.load(ouster_dir / "reference" / f"{name}.npz")
    for key in EXACT:
        assert got[key].dtype == ref[key].dtype or key == "frame_id", key
        assert got[key].shape == ref[key].shape, key
        assert np.array_equal(got[key], ref[key]), key
    assert np.abs(got["xyz"] - ref["xyz"]).max(initial=0.0) <= 1e-9
    assert str(got["profile"]) == str(ref["profile"])
    assert str(got["lidar_mode"]) == str(ref["lidar_mode"])


def _sha(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _sdk_decodes():
    return json.loads((COMMON_DIR / "vectors" / "ouster" / "sdk_decodes.json").read_text())["decodes"]


@pytest.mark.parametrize("case", _sdk_decodes(), ids=lambda c: f"{c['pcap'].split('/')[-1]}+{c['meta'].split('/')[-1]}")
def test_unreferenced_pcaps_match_ouster_sdk(case, shared_data):
    result = decode(shared_data / case["pcap"], shared_data / case["meta"])
    assert [f.frame_id for f in result.frames] == [f["frame_id"] for f in case["sdk_frames"]]
    for frame, want in zip(result.frames, case["sdk_frames"]):
        assert frame.valid_columns == want["valid_columns"]
        assert _sha(frame.range) == want["sha256"]["range"]
        assert _sha(frame.timestamp) == want["sha256"]["timestamp"]
        assert _sha(frame.measurement_id) == want["sha256"]["measurement_id"]
        assert _sha(frame.status) == want["sha256"]["status"]
        if "range2" in want["sha256"]:
            assert _sha(frame.range2) == want["sha256"]["range2"]


def test_empty_pcap_gives_clear_message(ouster_dir, tmp_path, capsys):
    rc = main(["ouster", "dump", str(ouster_dir / "pcaps" / "empty_pcap.pcap"), "-o", str(tmp_path / "x.npz")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "empty_pcap.pcap" in err and "empty capture" in err
    assert not (tmp_path / "x.npz").exists()
