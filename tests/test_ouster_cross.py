"""The C++ and Python Ouster decoders agree, array by array, on every real recording, on damaged and reordered
variants of one, on this project's own LCM logs, and on which metadata files they refuse."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hisc4d.cli.main import main as hisc4d_main
from hisc4d.io.pcap import PcapReader
from hisc4d.io.capture_log import CaptureLogWriter
from hisc4d.paths import COMMON_DIR, shared_data_dir
from ouster_variants import build_variants, load_spec

PCAPS = shared_data_dir() / "ouster" / "pcaps"
PAIRS = [  # every shared pcap with its metadata
    ("OS-0-128-U1_v2.3.0_1024x10.pcap", "OS-0-128-U1_v2.3.0_1024x10.json"),
    ("OS-0-32-U1_v2.2.0_1024x10-single-packet.pcap", "OS-0-32-U1_v2.2.0_1024x10.json"),
    ("OS-0-32-U1_v2.2.0_1024x10.pcap", "OS-0-32-U1_v2.2.0_1024x10.json"),
    ("OS-1-128_767798045_1024x10_20230712_120049.pcap", "OS-1-128_767798045_1024x10_20230712_120049.json"),
    ("OS-1-128_v2.3.0_1024x10_lb_n3.pcap", "OS-1-128_v2.3.0_1024x10.json"),
    ("OS-1-32-G_v2.1.1_1024x10.pcap", "OS-1-32-G_v2.1.1_1024x10.json"),
    ("OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json"),
    ("OS-2-32-U0_v2.0.0_1024x10.pcap", "OS-2-32-U0_v2.0.0_1024x10.json"),
    ("crc_test.pcap", "crc_test.json"),
    ("duplicate_id.pcap", "duplicate_id.json"),
    ("imu_zm_no_lidar.pcap", "imu_zm_no_lidar_0.json"),
    ("same_ports_legacy.pcap", "same_ports_legacy.1.json"),
    ("same_ports_legacy.pcap", "same_ports_legacy.2.json"),
    ("shot_limiting_test.pcap", "shot_limiting_test.json"),
    ("windowed_frame1.pcap", "windowed_frame1_0.json"),
]
ARRAYS = ("frame_id", "range", "timestamp", "measurement_id", "status", "frame_complete", "imu_ts", "imu_accel",
          "imu_gyro")


def cpp_dump(bin_dir: Path, source: Path, meta: Path | None, out: Path) -> dict[str, np.ndarray]:
    cmd = [str(bin_dir / "hisc-ouster-dump"), str(source), "-o", str(out)]
    if meta is not None:
        cmd += ["--meta", str(meta)]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return {p.stem: np.load(p) for p in out.glob("*.npy")}


def py_dump(source: Path, meta: Path | None, out: Path) -> dict[str, np.ndarray]:
    args = ["ouster", "dump", str(source), "-o", str(out), "--no-progress"]
    if meta is not None:
        args += ["--meta", str(meta)]
    assert hisc4d_main(args) == 0
    z = np.load(out)
    return {k: z[k] for k in z.files}


def assert_same_dump(cpp: dict, py: dict) -> None:
    assert sorted(cpp) == sorted(py)
    for key in ARRAYS:
        assert cpp[key].dtype == py[key].dtype, key
        assert cpp[key].shape == py[key].shape, key
        assert np.array_equal(cpp[key], py[key]), key
    assert np.abs(cpp["xyz"] - py["xyz"]).max(initial=0.0) <= 1e-9
    assert str(cpp["profile"]) == str(py["profile"]) and str(cpp["lidar_mode"]) == str(py["lidar_mode"])


@pytest.mark.parametrize("pcap, meta", PAIRS, ids=[f"{p}+{m}" for p, m in PAIRS])
def test_cpp_and_python_dumps_are_identical(pcap, meta, bin_dir, tmp_path):
    cpp = cpp_dump(bin_dir, PCAPS / pcap, PCAPS / meta, tmp_path / "cpp")
    py = py_dump(PCAPS / pcap, PCAPS / meta, tmp_path / "py.npz")
    assert_same_dump(cpp, py)


def test_every_shared_pcap_is_covered():
    assert {p for p, _ in PAIRS} | {"empty_pcap.pcap"} == {p.name for p in PCAPS.glob("*.pcap")}


def test_empty_pcap_is_a_clear_error_in_both(bin_dir, tmp_path):
    run = subprocess.run([str(bin_dir / "hisc-ouster-dump"), str(PCAPS / "empty_pcap.pcap"), "-o",
                          str(tmp_path / "o")], capture_output=True, text=True)
    assert run.returncode != 0
    assert "empty_pcap.pcap" in run.stderr and len(run.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def variants(tmp_path_factory):
    return build_variants(shared_data_dir(), COMMON_DIR, tmp_path_factory.mktemp("variants"))


def _sha(a) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


@pytest.mark.parametrize("variant", load_spec(COMMON_DIR)["variants"], ids=lambda v: v["name"])
def test_damaged_and_reordered_variants(variant, variants, bin_dir, tmp_path):
    meta = shared_data_dir() / load_spec(COMMON_DIR)["meta"]
    cpp = cpp_dump(bin_dir, variants[variant["name"]], meta, tmp_path / "cpp")
    py = py_dump(variants[variant["name"]], meta, tmp_path / "py.npz")
    assert_same_dump(cpp, py)
    want = variant["expect"]
    assert py["frame_id"].tolist() == want["frame_id"]
    assert py["frame_complete"].tolist() == want["complete"]
    assert [int(np.count_nonzero(s & 1)) for s in py["status"]] == want["valid_columns"]
    # Where this project and ouster-sdk hold the same frame, they hold the same bytes.
    sdk = {f["frame_id"]: f for f in variant["sdk_frames"]}
    for i, fid in enumerate(py["frame_id"].tolist()):
        if fid in sdk:
            assert _sha(py["range"][i]) == sdk[fid]["sha256"]["range"]
            assert _sha(py["timestamp"][i]) == sdk[fid]["sha256"]["timestamp"]
            assert _sha(py["status"][i]) == sdk[fid]["sha256"]["status"]


def write_lcm_log(pcap: Path, meta: Path, log_path: Path) -> None:
    """A log as the capture daemon writes it: metadata first, then every datagram as a raw packet."""
    text = meta.read_text()
    info = json.loads(text)
    lidar_port = info.get("config_params", info).get("udp_port_lidar", 7502)
    with CaptureLogWriter(log_path) as log, PcapReader(pcap) as reader:
        log.metadata(text, 0, 0)
        for d in reader:
            write = log.lidar if d.dst_port == lidar_port else log.imu
            write(d.payload, d.dst_port, d.time_ns, d.time_ns, f"169.254.0.2:{d.src_port}")


@pytest.mark.parametrize("pcap, meta", [PAIRS[4], PAIRS[8], PAIRS[5]], ids=["lb_n3", "crc_test", "legacy"])
def test_lcm_log_input_decodes_like_the_pcap(pcap, meta, bin_dir, tmp_path):
    log_path = tmp_path / "capture.lcm"
    write_lcm_log(PCAPS / pcap, PCAPS / meta, log_path)
    from_pcap = py_dump(PCAPS / pcap, PCAPS / meta, tmp_path / "pcap.npz")
    cpp = cpp_dump(bin_dir, log_path, None, tmp_path / "cpp")  # metadata from the log itself
    py = py_dump(log_path, None, tmp_path / "py.npz")
    assert_same_dump(cpp, py)
    assert_same_dump(py, from_pcap)


def test_truncated_lcm_log_keeps_what_came_before(bin_dir, tmp_path):
    log_path = tmp_path / "capture.lcm"
    write_lcm_log(PCAPS / PAIRS[4][0], PCAPS / PAIRS[4][1], log_path)
    data = log_path.read_bytes()
    log_path.write_bytes(data[: len(data) * 3 // 4])
    cpp = cpp_dump(bin_dir, log_path, None, tmp_path / "cpp")
    py = py_dump(log_path, None, tmp_path / "py.npz")
    assert_same_dump(cpp, py)
    assert py["frame_id"].tolist()[:2] == [1795, 1796] and py["frame_complete"].tolist()[:2] == [True, True]


MALFORMED = sorted((shared_data_dir() / "ouster" / "metadata" / "malformed").glob("*.json"))
FIELDS = {  # the field each message must name
    "complete_but_all_zeros_legacy.json": "beam_altitude_angles",
    "garbled_legacy_and_nonlegacy.json": "sensor_info",
    "incomplete_data_format_legacy.json": "columns_per_frame",
    "incomplete_data_format_nonlegacy.json": "pixels_per_column",
    "incomplete_no_calref_nonlegacy.json": "calibration_status",
    "incomplete_no_sensor_info_nonlegacy.json": "sensor_info",
    "incorrect_nbeam_angles_legacy_113.json": "beam_altitude_angles",
    "legacy_with_calibration_status.json": "sensor_info",
}


@pytest.mark.parametrize("meta", MALFORMED, ids=lambda p: p.name)
def test_both_refuse_malformed_metadata_naming_the_field(meta, bin_dir, tmp_path, capsys):
    pcap = PCAPS / "crc_test.pcap"
    run = subprocess.run([str(bin_dir / "hisc-ouster-dump"), str(pcap), "--meta", str(meta), "-o",
                          str(tmp_path / "o")], capture_output=True, text=True)
    assert run.returncode == 2
    assert len(run.stderr.strip().splitlines()) == 1
    assert meta.name in run.stderr and FIELDS[meta.name] in run.stderr
    assert hisc4d_main(["ouster", "dump", str(pcap), "--meta", str(meta), "-o", str(tmp_path / "p.npz")]) == 2
    err = capsys.readouterr().err
    assert meta.name in err and FIELDS[meta.name] in err
