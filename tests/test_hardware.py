"""hardware/: the machine-readable parts of the rig (parts list, diagrams, CAD, NUC provisioning) are consistent
with each other and with the rig file the software uses."""
from __future__ import annotations

import configparser
import importlib.util
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from hisc4d.paths import REPO_ROOT

HARDWARE = REPO_ROOT / "hardware"
NUC = HARDWARE / "nuc"
BIN = REPO_ROOT / "build" / "bin"
RIG = REPO_ROOT / "common" / "config" / "rig.json"


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(name, HARDWARE / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bill_of_materials_is_consistent():
    bom = json.loads((HARDWARE / "bom.json").read_text())
    parts = {p["id"]: p for p in bom["parts"]}
    assert len(parts) == len(bom["parts"]), "part ids must be unique"
    for p in bom["parts"]:
        assert p["qty"] >= 1 and p["mass_g"] >= 0 and p["power_w"] >= 0, p["id"]
        feeder = p.get("power_from")
        if p["power_w"] > 0:
            assert feeder in parts, f"{p['id']} draws power from an unknown part {feeder!r}"
    # The 24 V branch only feeds 24 V parts.
    for p in bom["parts"]:
        if p.get("power_from") in ("fuse_switch", "interface_box"):
            assert p["voltage_v"] == 24, p["id"]
    budget = load_tool("render_docs").budget(bom)
    assert budget["capacity_wh"] >= bom["battery_wh_min"]
    assert budget["hours"] >= 2.0, "a battery must last a long session with margin"
    # The sizes the paper gives for what rides in the backpack.
    assert parts["battery"]["size_mm"] == [200, 120, 50]
    assert parts["pn_receiver"]["size_mm"] == [130, 100, 30] and parts["pn_receiver"]["qty"] == 2
    assert parts["nuc"]["size_mm"] == [117, 112, 57]
    assert parts["pn_suit"]["qty"] == 2


def test_readme_tables_and_wiring_diagram_are_made_from_their_sources():
    run = subprocess.run([str(REPO_ROOT / ".venv/bin/python"), str(HARDWARE / "tools/render_docs.py"), "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "<svg" in (HARDWARE / "images" / "wiring.svg").read_text()


def test_bracket_renders_to_stl_and_matches_the_rig_file(tmp_path):
    export = load_tool("export_bracket")
    assert export.main(["-o", str(tmp_path), "--check"]) == 0
    triangles = export.read_ascii_stl(tmp_path / "helmet_bracket.stl")
    assert len(triangles) > 500
    extent = np.ptp(triangles.reshape(-1, 3), axis=0)
    assert (extent > 40).all() and (extent < 200).all(), "a helmet-sized part, in mm"
    mount = json.loads((tmp_path / "mount.json").read_text())
    rig = json.loads(RIG.read_text())["lidar_mount"]
    assert mount["tilt_down_deg"] == rig["tilt_down_deg"] == 45
    assert abs(mount["above_head_joint_mm"] / 1000 - rig["above_head_joint_m"]) < 5e-4
    assert abs(mount["forward_of_head_joint_mm"] / 1000 - rig["forward_of_head_joint_m"]) < 5e-4
    # A rig file that disagrees with the CAD is caught.
    wrong = json.loads(RIG.read_text())
    wrong["lidar_mount"]["tilt_down_deg"] = 40.0
    (tmp_path / "rig.json").write_text(json.dumps(wrong))
    assert export.main(["-o", str(tmp_path), "--check", "--rig", str(tmp_path / "rig.json")]) == 1


def test_systemd_unit_passes_systemd_analyze_verify(tmp_path):
    unit = (NUC / "hisc-capture.service").read_text()
    exec_start = re.search(r"^ExecStart=(\S+) (.*)$", unit, re.M)
    assert exec_start and exec_start.group(1) == "/usr/local/bin/hisc-capture"
    # Verify against the executable this build made (the installed path does not exist here).
    local = tmp_path / "hisc-capture.service"
    local.write_text(unit.replace("/usr/local/bin/hisc-capture", str(BIN / "hisc-capture")))
    run = subprocess.run(["systemd-analyze", "verify", "--man=no", str(local)], capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr.strip() == "", run.stderr
    # The unit's command line is one the daemon accepts.
    assert exec_start.group(2).startswith("run --rig ")
    help_text = subprocess.run([str(BIN / "hisc-capture"), "run", "--help"], capture_output=True, text=True).stdout
    assert "--rig" in help_text


def test_a_broken_unit_is_caught(tmp_path):
    unit = (NUC / "hisc-capture.service").read_text().replace("/usr/local/bin/hisc-capture", str(BIN / "hisc-capture"))
    local = tmp_path / "hisc-capture.service"
    local.write_text(unit.replace("Type=simple", "Type=sometimes"))
    run = subprocess.run(["systemd-analyze", "verify", "--man=no", str(local)], capture_output=True, text=True)
    assert "Type" in run.stderr or "type" in run.stderr


def read_keyfile(path: Path, **values) -> configparser.ConfigParser:
    text = path.read_text()
    for key, value in values.items():
        text = text.replace(f"@{key}@", value)
    assert "@" not in re.sub(r"^#.*$", "", text, flags=re.M), f"{path}: a placeholder is left"
    parser = configparser.ConfigParser(interpolation=None)
    parser.read_string(text, source=str(path))
    return parser


def test_network_manager_keyfiles_parse():
    wired = read_keyfile(NUC / "hisc-ouster.nmconnection", WIRED_IFACE="enp89s0")
    assert wired["connection"]["type"] == "ethernet" and wired["connection"]["interface-name"] == "enp89s0"
    assert wired["ipv4"]["method"] == "shared"
    hotspot = read_keyfile(NUC / "hisc-hotspot.nmconnection", WIFI_IFACE="wlo1", SSID="hisc-rig", PSK="correct horse")
    assert hotspot["connection"]["type"] == "wifi" and hotspot["wifi"]["mode"] == "ap"
    assert hotspot["wifi-security"]["key-mgmt"] == "wpa-psk"
    address = hotspot["ipv4"]["address1"].split("/")[0]
    assert address in (HARDWARE / "README.md").read_text(), "the README tells the phone's address"


def test_sysctl_and_udev_rule_parse():
    for line in (NUC / "60-hisc-net.conf").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            key, value = (s.strip() for s in line.split("="))
            assert re.fullmatch(r"[a-z_.]+", key) and value.isdigit(), line
    token = re.compile(r'^(?P<key>[A-Z_]+)(\{(?P<attr>[A-Za-z_]+)\})?(?P<op>==|!=|\+=|=|:=)"(?P<value>[^"]*)"$')
    rules = [l for l in (NUC / "70-hisc-button.rules").read_text().splitlines() if l.strip() and not l.startswith("#")]
    assert rules
    for rule in rules:
        fields = {}
        for part in (p.strip() for p in rule.split(", ")):
            m = token.match(part)
            assert m, f"70-hisc-button.rules: cannot parse {part!r}"
            fields[m["key"]] = m["value"]
        name = "/dev/" + fields["SYMLINK"]
        assert name == load_nuc_rig_module().BUTTON_DEVICE


def load_nuc_rig_module():
    spec = importlib.util.spec_from_file_location("rig_for_nuc", NUC / "rig_for_nuc.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(shutil.which("systemctl") is None, reason="systemctl is needed to enable the unit in a staged root")
def test_provision_stages_into_a_root_and_undoes(tmp_path):
    root = tmp_path / "root"
    args = [str(NUC / "provision.sh"), "--root", str(root), "--skip-build", "--wired-iface", "eth7",
            "--wifi-iface", "wlan7", "--ssid", "test-rig", "--psk", "a passphrase"]
    run = subprocess.run(args, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    for path in ("usr/local/bin/hisc-capture", "usr/local/bin/hisc-replay", "usr/local/bin/hisc-odom",
                 "etc/systemd/system/hisc-capture.service", "etc/udev/rules.d/70-hisc-button.rules",
                 "etc/sysctl.d/60-hisc-net.conf", "etc/NetworkManager/system-connections/hisc-hotspot.nmconnection"):
        assert (root / path).exists(), path
    assert (root / "etc/systemd/system/multi-user.target.wants/hisc-capture.service").is_symlink()
    keyfile = root / "etc/NetworkManager/system-connections/hisc-hotspot.nmconnection"
    assert keyfile.stat().st_mode & 0o077 == 0, "NetworkManager ignores keyfiles others can read"
    hotspot = configparser.ConfigParser(interpolation=None)
    hotspot.read(keyfile)
    assert hotspot["wifi"]["ssid"] == "test-rig" and hotspot["connection"]["interface-name"] == "wlan7"
    rig = json.loads((root / "etc/hisc/rig.json").read_text())
    assert rig["lidar_mount"] == json.loads(RIG.read_text())["lidar_mount"]
    assert len(rig["capture"]["http"]["pairing_token"]) >= 8
    assert rig["capture"]["button"]["device"] == "/dev/input/hisc-button"
    assert (root / "etc/hisc" / rig["ouster_metadata"]).exists()
    # A second run keeps the site's rig file.
    token = rig["capture"]["http"]["pairing_token"]
    assert subprocess.run(args, capture_output=True).returncode == 0
    assert json.loads((root / "etc/hisc/rig.json").read_text())["capture"]["http"]["pairing_token"] == token

    undo = subprocess.run([str(NUC / "provision.sh"), "--root", str(root), "--undo"], capture_output=True, text=True)
    assert undo.returncode == 0, undo.stderr
    left = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() or p.is_symlink())
    assert all(p.startswith("etc/hisc/") for p in left), left
    bad = subprocess.run([str(NUC / "provision.sh"), "--root", str(root), "--undo"], capture_output=True, text=True)
    assert bad.returncode == 1 and "nothing was provisioned" in bad.stderr
    wrong = subprocess.run([str(NUC / "provision.sh"), "--bogus"], capture_output=True, text=True)
    assert wrong.returncode == 1 and "--bogus" in wrong.stderr
