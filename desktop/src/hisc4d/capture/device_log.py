"""The device's LCM log of a session (capture-NNNN.lcm files in order, or a simulated capture.lcm): one pass reads
everything small (metadata, IMU, both performers' PN Studio frames, odometry, sync events); scans stream later.
A damaged or truncated file gives one warning with the file and the byte offset; every event before it is used."""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import lcm
import numpy as np
from tqdm import tqdm

from hisc4d.capture.performer import PerformerMotion, bvh_of_stream, unwrap_u32
from hisc4d.capture.trajectory import Trajectory
from hisc4d.errors import file_error
from hisc4d.io.datagram import Datagram
from hisc4d.io.lcmlog import LogEvent
from hisc4d.io.ouster.metadata import SensorInfo, parse_metadata
from hisc4d.io.ouster.packet_format import make_packet_format
from hisc4d.io.ouster.packets import check_imu, imu_samples
from hisc4d.io.ouster.source import ImuBatch
from hisc4d.mocap.pns_datagram import PnsAssembler, PnsPacket
from hisc4d.mocap.pns_frame import PnsSkeleton
from hisc4d.msgs import (
    CHANNEL_MOCAP,
    CHANNEL_ODOMETRY,
    CHANNEL_OUSTER_IMU,
    CHANNEL_OUSTER_LIDAR,
    CHANNEL_OUSTER_METADATA,
    CHANNEL_SYNC,
    mocap_datagram_t,
    odometry_pose_t,
    raw_packet_t,
    sensor_metadata_t,
    sync_event_t,
)

PN_RATE_HZ = 100.0


def log_files(folder: Path) -> list[Path]:
    """The session's files in recording order: manifest.json's "files" when it lists them, else capture-*.lcm
    sorted, else a single *.lcm (a simulated capture's capture.lcm)."""
    manifest = folder / "manifest.json"
    if manifest.is_file():
        try:
            doc = json.loads(manifest.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise file_error(manifest, f"not readable JSON ({exc})") from None
        names = doc.get("files") if isinstance(doc, dict) else None
        if names:
            files = [folder / (n if isinstance(n, str) else n.get("name", "")) for n in names]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise file_error(manifest, f"lists files that are not there: {', '.join(missing)}")
            return files
    files = sorted(folder.glob("capture-*.lcm"))
    return files or sorted(folder.glob("*.lcm"))


def iter_events(path: Path, warn: Callable[[str], None],
                progress: Callable[[int], None] | None = None) -> Iterator[LogEvent]:
    """Events of one file; damage ends it with one warning naming the file and the byte offset of the damage.
    progress, when given, is told the bytes each event took."""
    try:
        log = lcm.EventLog(str(path), "r")
    except OSError as exc:
        raise file_error(path, f"cannot be opened as an LCM log ({exc})") from None
    size = path.stat().st_size
    good_end, n = 0, 0
    try:
        while True:
            try:
                ev = log.read_next_event()
            except (OSError, ValueError) as exc:
                warn(f"{path}: damaged at byte {good_end} of {size} after event {n} ({exc}); the events before it "
                     "are used")
                return
            if ev is None:
                break
            n += 1
            end = log.tell()
            if progress is not None:
                progress(end - good_end)
            good_end = end
            yield LogEvent(ev.eventnum, ev.timestamp, ev.channel, ev.data)
        if good_end < size:
            warn(f"{path}: truncated or damaged at byte {good_end} of {size} after event {n}; the events before it "
                 "are used")
    finally:
        log.close()


@dataclass
class _Stream:
    """Frames of one avatar as they were assembled."""
    name: str
    index: int
    values: list = field(default_factory=list)
    counter: list = field(default_factory=list)
    host_ns: list = field(default_factory=list)


@dataclass
class DeviceLog:
    files: list[Path]
    info: SensorInfo
    metadata_json: str
    imu: ImuBatch
    streams: dict[int, PerformerMotion]  # by avatar index
    avatar_names: dict[int, str]
    odometry: Trajectory | None
    odometry_states: np.ndarray | None
    sync_events: list[dict]
    mocap_rejects: dict[str, int]
    warnings: list[str]


def read_device_log(files: list[Path], warn: Callable[[str], None], progress: bool = False) -> DeviceLog:
    if not files:
        raise file_error("capture", "no LCM log files")
    info, meta_text, fmt = None, "", None
    imu_ts, imu_acc, imu_gyro = [], [], []
    assemblers: dict[str, PnsAssembler] = {}
    streams: dict[int, _Stream] = {}
    odo, sync_events = [], []
    warnings: list[str] = []

    def note(msg: str) -> None:
        warnings.append(msg)
        warn(msg)

    bar = tqdm(total=sum(f.stat().st_size for f in files), unit="B", unit_scale=True, desc="reading the log",
               disable=not progress, leave=False)
    for path in files:
        for ev in iter_events(path, note, bar.update):
            try:
                if ev.channel == CHANNEL_OUSTER_METADATA and info is None:
                    meta_text = sensor_metadata_t.decode(ev.data).json
                    info = parse_metadata(meta_text, f"{path} ({CHANNEL_OUSTER_METADATA})")
                    fmt = make_packet_format(info)
                elif ev.channel == CHANNEL_OUSTER_IMU and info is not None:
                    p = bytes(raw_packet_t.decode(ev.data).data)
                    if check_imu(p, fmt, info) is None:
                        ts, acc, gyro = imu_samples(p, fmt)
                        imu_ts.append(ts)
                        imu_acc.append(acc)
                        imu_gyro.append(gyro)
                elif ev.channel == CHANNEL_MOCAP:
                    m = mocap_datagram_t.decode(ev.data)
                    asm = assemblers.setdefault(m.source, PnsAssembler())
                    out = asm.add(bytes(m.data))
                    if isinstance(out, PnsPacket):
                        h = out.header
                        s = streams.setdefault(h.avatar_index, _Stream(h.avatar_name, h.avatar_index))
                        s.values.append(out.values)
                        s.counter.append(h.frame_index if h.frame_index is not None else -1)
                        s.host_ns.append(m.host_mono_ns)
                elif ev.channel == CHANNEL_ODOMETRY:
                    o = odometry_pose_t.decode(ev.data)
                    w, x, y, z = o.orientation
                    odo.append((o.sensor_time_ns * 1e-9, *o.position, x, y, z, w, o.state))
                elif ev.channel == CHANNEL_SYNC:
                    s = sync_event_t.decode(ev.data)
                    sync_events.append({"stream": s.stream, "kind": "start" if s.kind == s.KIND_START else "end",
                                        "peak_time_s": s.peak_time_ns * 1e-9, "peak_height_m": s.peak_height,
                                        "prominence_m": s.prominence, "fit_stderr_s": s.fit_stderr_ns * 1e-9})
            except (ValueError, struct.error) as exc:
                note(f"{path}: event {ev.eventnum} on {ev.channel} cannot be decoded ({exc}); skipped")
    bar.close()
    if info is None:
        raise file_error(files[0], f"no {CHANNEL_OUSTER_METADATA} message in the log")
    rejects: dict[str, int] = {}
    for asm in assemblers.values():
        asm.flush()
        for r, k in asm.rejects.items():
            rejects[r.value] = rejects.get(r.value, 0) + k
    motions = {i: _motion_of(s, files[0]) for i, s in streams.items() if s.values}
    odometry = states = None
    if odo:
        a = np.array(odo)
        odometry = Trajectory(a[:, 0], a[:, 1:4], a[:, 4:8], source=f"{files[0].parent} ({CHANNEL_ODOMETRY})")
        states = a[:, 8].astype(np.int8)
    imu = ImuBatch(np.concatenate(imu_ts) if imu_ts else np.zeros(0, np.uint64),
                   np.concatenate(imu_acc) if imu_acc else np.zeros((0, 3)),
                   np.concatenate(imu_gyro) if imu_gyro else np.zeros((0, 3)))
    return DeviceLog(files, info, meta_text, imu, motions, {i: s.name for i, s in streams.items()}, odometry,
                     states, sync_events, rejects, warnings)


def _motion_of(s: _Stream, path: Path) -> PerformerMotion:
    values = np.array(s.values, np.float32)
    skel = PnsSkeleton(joints=59, with_displacement=True)
    if values.shape[1] != skel.value_count:
        raise file_error(path, f"avatar {s.index} ({s.name}): frames of {values.shape[1]} values; only PN Studio's "
                               f"59-joint broadcast with displacement ({skel.value_count} values) is read")
    counter = np.array(s.counter, np.int64)
    if (counter < 0).any():
        index = np.arange(len(counter), dtype=np.int64)  # no frame index in the header: arrival order
    else:
        index = unwrap_u32(counter)
    order = np.argsort(index, kind="stable")
    index, values, host = index[order], values[order], np.array(s.host_ns, np.int64)[order]
    keep = np.concatenate([[True], np.diff(index) > 0])  # a repeated frame is kept once
    index, values, host = index[keep], values[keep], host[keep]
    bvh = bvh_of_stream(values, PN_RATE_HZ, f"{path} (avatar {s.index} {s.name})")
    return PerformerMotion("", bvh, index / PN_RATE_HZ, index, host, str(path), s.name)


def lidar_datagrams(files: list[Path], warn: Callable[[str], None]) -> Iterator[Datagram]:
    """The lidar and IMU datagrams of every file in order (for the frame assembler)."""
    for path in files:
        for ev in iter_events(path, warn):
            if ev.channel in (CHANNEL_OUSTER_LIDAR, CHANNEL_OUSTER_IMU):
                try:
                    m = raw_packet_t.decode(ev.data)
                except (ValueError, struct.error):
                    warn(f"{path}: event {ev.eventnum} on {ev.channel} is not a raw_packet_t; skipped")
                    continue
                yield Datagram(time_ns=m.host_real_ns, src_port=0, dst_port=m.port, payload=bytes(m.data),
                               stream="lidar" if ev.channel == CHANNEL_OUSTER_LIDAR else "imu")
