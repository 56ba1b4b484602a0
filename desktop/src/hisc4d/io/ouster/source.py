"""Decoded Ouster data from a pcap or from the project's own LCM log: frames, IMU samples and counts.

`iter_decode` streams (frames are large: 20 minutes of OS1-128 is 24,000 of them); `decode` collects.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hisc4d.errors import HiscError, file_error
from hisc4d.io.datagram import Datagram
from hisc4d.io.lcmlog import LcmLogReader
from hisc4d.io.ouster.frames import FrameAssembler, LidarFrame
from hisc4d.io.ouster.metadata import SensorInfo, load_metadata, parse_metadata
from hisc4d.io.ouster.packet_format import PacketFormat, make_packet_format
from hisc4d.io.ouster.packets import check_imu, check_lidar, imu_samples
from hisc4d.io.pcap import PcapReader

LCM_MAGIC = b"\xed\xa1\xda\x01"
CHANNELS = ("OUSTER_LIDAR", "OUSTER_IMU")
METADATA_CHANNEL = "OUSTER_METADATA"


@dataclass
class ImuBatch:
    ts: np.ndarray     # (N,) uint64 ns
    accel: np.ndarray  # (N, 3) m/s^2
    gyro: np.ndarray   # (N, 3) rad/s


@dataclass
class DecodeStats:
    datagrams: int = 0
    lidar_packets: int = 0
    imu_packets: int = 0
    other_port: int = 0
    rejected: Counter = field(default_factory=Counter)  # "lidar.truncated", "imu.wrong_init_id", ...
    frames: int = 0
    partial_frames: int = 0
    late: int = 0
    duplicate: int = 0
    damage: str | None = None  # what went wrong with the input after the part that was read

    def summary(self) -> str:
        parts = [f"{self.frames} frames ({self.frames - self.partial_frames} complete, {self.partial_frames} partial)",
                 f"{self.lidar_packets} lidar and {self.imu_packets} IMU packets of {self.datagrams} datagrams"]
        if self.other_port:
            parts.append(f"{self.other_port} on other ports")
        if self.late or self.duplicate:
            parts.append(f"{self.late} late, {self.duplicate} duplicate")
        if self.rejected:
            parts.append("rejected: " + ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())))
        return "; ".join(parts)


def is_lcm_log(path: Path) -> bool:
    with open(path, "rb") as fh:
        return fh.read(4) == LCM_MAGIC


def lcm_datagrams(reader: LcmLogReader) -> Iterator[Datagram]:
    from hisc4d.msgs import raw_packet_t

    for ev in reader:
        if ev.channel in CHANNELS:
            try:
                m = raw_packet_t.decode(ev.data)
            except (ValueError, struct.error) as exc:
                raise file_error(reader.path, f"event {reader.events_read} on {ev.channel} is not a raw_packet_t "
                                              f"({exc})") from None
            yield Datagram(time_ns=m.host_real_ns, src_port=0, dst_port=m.port, payload=bytes(m.data),
                           stream="lidar" if ev.channel == CHANNELS[0] else "imu")


def lcm_metadata(path: Path) -> SensorInfo:
    """The first metadata message of a log (the device writes it at the start of every file)."""
    from hisc4d.msgs import sensor_metadata_t

    with LcmLogReader(path) as reader:
        for ev in reader:
            if ev.channel == METADATA_CHANNEL:
                return parse_metadata(sensor_metadata_t.decode(ev.data).json, f"{path} ({METADATA_CHANNEL})")
    raise file_error(path, f"no {METADATA_CHANNEL} message in the log; give the metadata file with --meta")


class StreamClassifier:
    """Lidar or IMU by port; by size when the metadata names no port (old firmware)."""

    def __init__(self, info: SensorInfo, fmt: PacketFormat):
        self.info, self.fmt = info, fmt
        self.by_port = info.udp_port_lidar is not None and info.udp_port_imu is not None

    def __call__(self, d: Datagram) -> str | None:
        lidar_on = self.info.lidar_profile != "OFF"
        imu_on = self.info.imu_profile != "OFF"
        if d.stream is not None:
            return d.stream if (lidar_on if d.stream == "lidar" else imu_on) else None
        if not self.by_port:
            if lidar_on and len(d.payload) == self.fmt.lidar_packet_size:
                return "lidar"
            if imu_on and len(d.payload) == self.fmt.imu_packet_size:
                return "imu"
            return None
        is_lidar = lidar_on and d.dst_port == self.info.udp_port_lidar
        is_imu = imu_on and d.dst_port == self.info.udp_port_imu
        if is_lidar and is_imu:  # one port for both: the size tells
            return "imu" if len(d.payload) == self.fmt.imu_packet_size else "lidar"
        return "lidar" if is_lidar else "imu" if is_imu else None


def open_datagrams(path: Path) -> tuple[Iterator[Datagram], Callable[[], str | None]]:
    """Datagrams of a pcap or LCM log, and a function that says, afterwards, how the input was damaged."""
    if not path.is_file():
        raise file_error(path, "no such file")
    if is_lcm_log(path):
        reader = LcmLogReader(path)
        return lcm_datagrams(reader), lambda: reader.damage
    return iter(PcapReader(path)), lambda: None


def iter_decode_datagrams(datagrams: Iterable[Datagram], info: SensorInfo, stats: DecodeStats,
                          progress: Callable[[int], None] | None = None) -> Iterator[LidarFrame | ImuBatch]:
    """Frames and IMU batches, in arrival order, from datagrams of any origin (file, socket, log)."""
    fmt = make_packet_format(info)
    classify = StreamClassifier(info, fmt)
    assembler = FrameAssembler(info, fmt)
    try:
        for d in datagrams:
            stats.datagrams += 1
            if progress:
                progress(len(d.payload))
            kind = classify(d)
            if kind is None:
                stats.other_port += 1
                continue
            p = d.payload
            reason = check_lidar(p, fmt, info) if kind == "lidar" else check_imu(p, fmt, info)
            if reason is not None:
                stats.rejected[f"{kind}.{reason.value}"] += 1
                continue
            if kind == "lidar":
                stats.lidar_packets += 1
                yield from assembler.add(p)
            else:
                stats.imu_packets += 1
                yield ImuBatch(*imu_samples(p, fmt))
    finally:
        # Whatever ends the input (its end or damage), the frames still open are not lost.
        pending = assembler.flush()
        stats.frames = assembler.stats.frames
        stats.partial_frames = assembler.stats.partial
        stats.late = assembler.stats.late
        stats.duplicate = assembler.stats.duplicate
    yield from pending


def iter_decode(path: str | Path, info: SensorInfo, stats: DecodeStats | None = None,
                progress: Callable[[int], None] | None = None) -> Iterator[LidarFrame | ImuBatch]:
    """Frames and IMU batches of a file. A damaged input ends the stream after everything before the damage,
    and `stats.damage` says what happened."""
    path = Path(path)
    stats = stats if stats is not None else DecodeStats()
    datagrams, damage = open_datagrams(path)

    def guarded() -> Iterator[Datagram]:
        try:
            yield from datagrams
        except HiscError as exc:
            stats.damage = str(exc)

    yield from iter_decode_datagrams(guarded(), info, stats, progress)
    if stats.damage is None:
        stats.damage = damage()


@dataclass
class DecodeResult:
    info: SensorInfo
    frames: list[LidarFrame]
    imu: ImuBatch
    stats: DecodeStats


def resolve_metadata(path: Path, meta: str | Path | None) -> SensorInfo:
    """The given file; else the log's own metadata; else NAME.json beside a pcap."""
    if meta is not None:
        return load_metadata(meta)
    if path.is_file() and is_lcm_log(path):
        return lcm_metadata(path)
    beside = path.with_suffix(".json")
    if beside.is_file():
        return load_metadata(beside)
    raise file_error(path, "no metadata: give --meta (no .json of the same name beside it)")


def decode(path: str | Path, meta: str | Path | SensorInfo | None = None,
           progress: Callable[[int], None] | None = None) -> DecodeResult:
    path = Path(path)
    info = meta if isinstance(meta, SensorInfo) else resolve_metadata(path, meta)
    stats = DecodeStats()
    frames, ts, accel, gyro = [], [], [], []
    for item in iter_decode(path, info, stats, progress):
        if isinstance(item, LidarFrame):
            frames.append(item)
        else:
            ts.append(item.ts)
            accel.append(item.accel)
            gyro.append(item.gyro)
    imu = ImuBatch(
        np.concatenate(ts) if ts else np.zeros(0, np.uint64),
        np.concatenate(accel) if accel else np.zeros((0, 3)),
        np.concatenate(gyro) if gyro else np.zeros((0, 3)),
    )
    return DecodeResult(info, frames, imu, stats)
