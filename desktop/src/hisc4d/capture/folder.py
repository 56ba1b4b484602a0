"""`open_capture(folder)`: the device's log folder (or a simulated capture) or a folder without the device (Ouster
pcap + metadata JSON + one Axis Studio BVH per performer, told apart by capture.json or by arguments)."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hisc4d.capture.device_log import DeviceLog, lidar_datagrams, log_files, read_device_log
from hisc4d.capture.performer import PerformerMotion
from hisc4d.capture.scans import Scan, scan_of
from hisc4d.capture.trajectory import Trajectory
from hisc4d.errors import HiscError, file_error
from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.metadata import SensorInfo, load_metadata
from hisc4d.io.ouster.source import DecodeStats, ImuBatch, iter_decode, iter_decode_datagrams
from hisc4d.io.ouster.xyz import make_xyz_lut
from hisc4d.io.pcap import PcapReader
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.io.ouster.packets import check_imu, imu_samples
from hisc4d.mocap.bvh import read_bvh
from hisc4d.paths import COMMON_DIR

ROLES = ("wearer", "second")
CAPTURE_FILE = "capture.json"  # {"wearer": "a.bvh", "second": "b.bvh"} (or avatar names / indices for a log)


def _stderr_warn(msg: str) -> None:
    print(f"hisc4d: warning: {msg}", file=sys.stderr)


@dataclass
class Capture:
    root: Path
    kind: str                          # "device" (LCM log) or "pcap" (no device: pcap + BVH)
    info: SensorInfo
    performers: dict[str, PerformerMotion]  # by role
    lidar_files: list[Path]
    odometry: Trajectory | None = None
    sync_events: list[dict] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    _imu: ImuBatch | None = None
    _warn: Callable[[str], None] = _stderr_warn

    def scans(self, start: int = 0, stop: int | None = None, stats: DecodeStats | None = None) -> Iterator[Scan]:
        """Scans in order, decoded one at a time; index counts every frame from the first. A damaged file ends
        its part with one warning; the scans before the damage are given."""
        lut = make_xyz_lut(self.info)
        stats = stats if stats is not None else DecodeStats()
        if self.kind == "device":
            items = iter_decode_datagrams(lidar_datagrams(self.lidar_files, self._note), self.info, stats)
        else:
            items = iter_decode(self.lidar_files[0], self.info, stats)
        index = 0
        for item in items:
            if not isinstance(item, LidarFrame):
                continue
            if stop is not None and index >= stop:
                break
            if index >= start:
                yield scan_of(index, item, lut)
            index += 1
        if stats.damage:
            self._note(stats.damage)

    def imu(self) -> ImuBatch:
        """The Ouster IMU's samples (sensor clock ns); read from the pcap on first use for a folder without the
        device."""
        if self._imu is None:
            self._imu = _pcap_imu(self.lidar_files[0], self.info)
        return self._imu

    def _note(self, msg: str) -> None:
        if msg not in self.warnings:
            self.warnings.append(msg)
            self._warn(msg)


def _pcap_imu(path: Path, info: SensorInfo) -> ImuBatch:
    fmt = make_packet_format(info)
    ts, acc, gyro = [], [], []
    reader = PcapReader(path)
    try:
        for d in reader:
            if d.dst_port == info.udp_port_imu or (info.udp_port_imu is None and len(d.payload) == fmt.imu_packet_size):
                if check_imu(d.payload, fmt, info) is None:
                    a, b, c = imu_samples(d.payload, fmt)
                    ts.append(a)
                    acc.append(b)
                    gyro.append(c)
    except HiscError:
        pass  # a damaged pcap: the samples before the damage are kept (the scans' pass says where)
    finally:
        reader.close()
    return ImuBatch(np.concatenate(ts) if ts else np.zeros(0, np.uint64),
                    np.concatenate(acc) if acc else np.zeros((0, 3)),
                    np.concatenate(gyro) if gyro else np.zeros((0, 3)))


def _capture_file(folder: Path) -> dict:
    path = folder / CAPTURE_FILE
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise file_error(path, f"not readable JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise file_error(path, 'must be an object like {"wearer": "a.bvh", "second": "b.bvh"}')
    return doc


def _rig_performers() -> dict[str, int]:
    rig = json.loads((COMMON_DIR / "config" / "rig.json").read_text())
    return {p["name"]: int(p["avatar_index"]) for p in rig["performers"]}


def open_capture(folder: str | Path, wearer: str | None = None, second: str | None = None,
                 warn: Callable[[str], None] = _stderr_warn, progress: bool = False) -> Capture:
    """`wearer` / `second`: a BVH file name (folder without the device) or an avatar name or index (device log);
    they override capture.json, which overrides the defaults (wearer.bvh / second.bvh; the rig file's avatars)."""
    root = Path(folder)
    if not root.is_dir():
        raise file_error(root, "not a capture folder")
    doc = _capture_file(root)
    chosen = {"wearer": wearer if wearer is not None else doc.get("wearer"),
              "second": second if second is not None else doc.get("second")}
    files = log_files(root)
    if files:
        return _open_device(root, files, chosen, warn, progress)
    return _open_pcap(root, chosen, doc, warn)


def _open_device(root: Path, files: list[Path], chosen: dict, warn, progress: bool) -> Capture:
    log: DeviceLog = read_device_log(files, warn, progress)
    defaults = _rig_performers()
    performers = {}
    for role in ROLES:
        want = chosen[role] if chosen[role] is not None else defaults.get(role)
        index = _avatar_index(want, log.avatar_names)
        if index is None or index not in log.streams:
            if chosen[role] is not None:
                names = ", ".join(f"{i} {n!r}" for i, n in sorted(log.avatar_names.items())) or "none"
                raise file_error(root, f"no performer {want!r} for the {role} in the log (avatars: {names})")
            msg = f"{root}: no PN Studio frames of the {role} (avatar {want}) in the log"
            log.warnings.append(msg)
            warn(msg)
            continue
        m = log.streams[index]
        m.name = role
        performers[role] = m
    cap = Capture(root, "device", log.info, performers, files, log.odometry, log.sync_events, list(log.warnings),
                  log.imu, warn)
    return cap


def _avatar_index(want, names: dict[int, str]) -> int | None:
    if want is None:
        return None
    if isinstance(want, int) or (isinstance(want, str) and want.lstrip("-").isdigit()):
        return int(want)
    for i, n in names.items():
        if n == want:
            return i
    return None


def _open_pcap(root: Path, chosen: dict, doc: dict, warn) -> Capture:
    pcaps = sorted(root.glob("*.pcap")) + sorted(root.glob("*.pcapng"))
    if doc.get("pcap"):
        pcaps = [root / doc["pcap"]]
    if not pcaps:
        raise file_error(root, "neither an LCM log (capture-*.lcm, *.lcm) nor an Ouster pcap in the folder")
    if len(pcaps) > 1:
        raise file_error(root, f"{len(pcaps)} pcap files; name the one to use in {CAPTURE_FILE} (\"pcap\": ...)")
    pcap = pcaps[0]
    meta = root / doc["metadata"] if doc.get("metadata") else pcap.with_suffix(".json")
    if not meta.is_file():
        jsons = [p for p in sorted(root.glob("*.json")) if p.name not in (CAPTURE_FILE, "manifest.json")]
        if len(jsons) != 1:
            raise file_error(root, f"no metadata JSON for {pcap.name}: name it in {CAPTURE_FILE} (\"metadata\": ...)")
        meta = jsons[0]
    info = load_metadata(meta)
    bvhs = sorted(root.glob("*.bvh"))
    performers = {}
    for role in ROLES:
        name = chosen[role]
        if name is None and (root / f"{role}.bvh").is_file():
            name = f"{role}.bvh"
        if name is None:
            if bvhs:
                raise file_error(root, f"which BVH is the {role}'s? Give {CAPTURE_FILE} "
                                       '{"wearer": "a.bvh", "second": "b.bvh"} or --wearer / --second')
            continue
        path = root / name
        if not path.is_file():
            raise file_error(path, f"no such BVH file (the {role}'s)")
        bvh = read_bvh(path)
        n = bvh.frame_count
        performers[role] = PerformerMotion(role, bvh, np.arange(n) * bvh.frame_time, np.arange(n, dtype=np.int64),
                                           None, str(path), path.name)
    return Capture(root, "pcap", info, performers, [pcap], warnings=[], _warn=warn)
