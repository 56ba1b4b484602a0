"""Metadata: every real file parses; every broken one fails with one line naming the file and the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hisc4d.errors import HiscError
from hisc4d.io.ouster.metadata import load_metadata, parse_metadata
from hisc4d.paths import shared_data_dir

OUSTER = shared_data_dir() / "ouster"
GOOD = sorted(OUSTER.glob("metadata/*.json")) + sorted(OUSTER.glob("pcaps/*.json"))
MALFORMED = {
    "complete_but_all_zeros_legacy.json": "beam_altitude_angles: all zero",
    "garbled_legacy_and_nonlegacy.json": "sensor_info: missing",
    "incomplete_data_format_legacy.json": "data_format.columns_per_frame: missing",
    "incomplete_data_format_nonlegacy.json": "lidar_data_format.pixels_per_column: missing",
    "incomplete_no_calref_nonlegacy.json": "calibration_status: missing",
    "incomplete_no_sensor_info_nonlegacy.json": "sensor_info: missing",
    "incorrect_nbeam_angles_legacy_113.json": "beam_altitude_angles: 63 values, expected 16",
    "legacy_with_calibration_status.json": "sensor_info: missing",
}


@pytest.mark.parametrize("path", GOOD, ids=lambda p: p.name)
def test_real_metadata_parses(path):
    info = load_metadata(path)
    assert info.beam_altitude_angles.shape == (info.pixels_per_column,)
    assert info.columns_per_frame in (512, 1024, 2048, 4096)


def test_every_malformed_file_is_listed():
    assert sorted(p.name for p in (OUSTER / "metadata" / "malformed").glob("*.json")) == sorted(MALFORMED)


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_metadata_names_the_field(name):
    path = OUSTER / "metadata" / "malformed" / name
    with pytest.raises(HiscError) as exc:
        load_metadata(path)
    message = str(exc.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert MALFORMED[name] in message


def test_nested_and_legacy_forms_agree():
    a = load_metadata(OUSTER / "metadata" / "3_0_1_os-122246000293-128.json")
    b = load_metadata(OUSTER / "metadata" / "3_0_1_os-122246000293-128_legacy.json")
    assert a.nested and not b.nested
    for key in ("serial", "init_id", "lidar_profile", "columns_per_frame", "pixels_per_column", "udp_port_lidar"):
        assert getattr(a, key) == getattr(b, key), key
    assert np.array_equal(a.beam_altitude_angles, b.beam_altitude_angles)
    assert np.array_equal(a.lidar_to_sensor_transform, b.lidar_to_sensor_transform)


def test_firmware_1_without_data_format_uses_mode_and_product_line():
    info = load_metadata(OUSTER / "metadata" / "1_12_os1-991913000010-64.json")
    assert (info.columns_per_frame, info.pixels_per_column, info.columns_per_packet) == (1024, 64, 16)
    assert info.lidar_profile == "LEGACY"


def _good_doc() -> dict:
    return json.loads((OUSTER / "pcaps" / "crc_test.json").read_text())


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["lidar_data_format"].__setitem__("udp_profile_lidar", "RNG99"), "udp_profile_lidar: unknown"),
        (lambda d: d["lidar_data_format"].__setitem__("columns_per_frame", "wide"), "columns_per_frame: expected a"),
        (lambda d: d["config_params"].__setitem__("lidar_mode", "fast"), "lidar_mode: 'fast'"),
        (lambda d: d["beam_intrinsics"].__setitem__("beam_azimuth_angles", [1.0] * 3), "beam_azimuth_angles: 3"),
        (lambda d: d["lidar_intrinsics"].__setitem__("lidar_to_sensor_transform", [1, 0]), "lidar_to_sensor_trans"),
        (lambda d: d["lidar_data_format"].__setitem__("column_window", [0, 9999]), "column_window"),
    ],
)
def test_wrong_values_name_their_field(edit, field):
    doc = _good_doc()
    edit(doc)
    with pytest.raises(HiscError, match=field):
        parse_metadata(json.dumps(doc), "edited.json")


def test_not_json_names_the_position():
    with pytest.raises(HiscError, match=r"bad\.json: not valid JSON \(line 1"):
        parse_metadata('{"sensor_info": ', "bad.json")


def test_lidar_off_when_port_zero():
    assert load_metadata(OUSTER / "pcaps" / "imu_zm_no_lidar_0.json").lidar_profile == "OFF"
