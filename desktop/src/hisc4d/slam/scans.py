"""The LiDAR scans of a capture, read only for the frames asked for (SLAM needs keyframes, not all 20 a second).

A capture is a folder (the simulator's or a converted one: `ouster.pcap` + `ouster.json`; or the device's session:
its capture-NNNN.lcm files, read in recording order as one stream, or a simulated `capture.lcm`), or one pcap / LCM
file. Frames are chosen by their scan-end time; only their packets are decoded, with the project's own decoder
(`hisc4d.io.ouster`). A classic pcap of whole datagrams is walked by a small record scanner (a few microseconds a
record); anything else goes through the general readers.
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hisc4d.capture.device_log import log_files
from hisc4d.errors import HiscError, file_error
from hisc4d.io.ouster.frames import decode_frame, window_slots
from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.io.ouster.packet_format import PacketFormat, make_packet_format
from hisc4d.io.ouster.packets import check_imu, check_lidar, imu_samples
from hisc4d.io.ouster.source import StreamClassifier, is_lcm_log, open_datagrams, resolve_metadata
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.slam.lcm_walk import RELEASE_BYTES, log_events, raw_packet_payload, release

NS = 1e-9


@dataclass(frozen=True)
class CaptureFiles:
    lidar: tuple[Path, ...]  # the pcap, or the LCM logs in recording order, holding the Ouster packets
    meta: Path | None        # metadata JSON (None: the first log's own)
    is_log: bool

    @property
    def name(self) -> str:
        """The capture in messages: its file, or the first and last of several logs."""
        if len(self.lidar) == 1:
            return str(self.lidar[0])
        return f"{self.lidar[0]} .. {self.lidar[-1]} ({len(self.lidar)} files)"


@dataclass
class Scan:
    frame_id: int
    end_time: float            # s, sensor clock: the last valid column's time
    column_times: np.ndarray   # (W,) s, NaN for a missing column
    xyz: np.ndarray            # (H, W, 3) sensor frame, 0 where no return
    complete: bool


def find_capture(path: str | Path, meta: str | Path | None = None) -> CaptureFiles:
    """The packet files of a capture folder (ouster.pcap beside its json first, else the session's LCM logs in
    recording order) or file."""
    path = Path(path)
    meta = Path(meta) if meta is not None else None
    if path.is_dir():
        pcaps = sorted(path.glob("*.pcap")) + sorted(path.glob("*.pcapng"))
        for pcap in pcaps:
            json = pcap.with_suffix(".json")
            if meta is not None or json.is_file():
                return CaptureFiles((pcap,), meta or json, False)
        logs = log_files(path)
        if logs:
            return CaptureFiles(tuple(logs), meta, True)
        raise file_error(path, "no Ouster capture here (an ouster.pcap with its .json, or LCM logs)")
    if not path.is_file():
        raise file_error(path, "no such capture file or folder")
    if is_lcm_log(path):
        return CaptureFiles((path,), meta, True)
    json = meta or path.with_suffix(".json")
    if not json.is_file():
        raise file_error(path, "a pcap without metadata: give --meta (no .json of the same name beside it)")
    return CaptureFiles((path,), json, False)


def sensor_info(files: CaptureFiles) -> SensorInfo:
    return resolve_metadata(files.lidar[0], files.meta)


def _whole_pcap_payloads(path: Path) -> Iterator[bytes] | None:
    """UDP payloads of a little-endian classic Ethernet/IPv4 pcap of whole datagrams, or None when the file is
    anything else (pcapng, other link types, IP fragments among its first records)."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or struct.unpack("<I", head[:4])[0] not in (0xA1B2C3D4, 0xA1B23C4D):
        return None
    if struct.unpack("<I", head[20:24])[0] & 0x0FFFFFFF != 1:
        return None
    try:
        probe = _pcap_udp(path, limit=200)
        for _ in probe:
            pass
    except _Fragmented:
        return None
    return _pcap_udp(path)


class _Fragmented(Exception):
    pass


def _pcap_udp(path: Path, limit: int | None = None) -> Iterator[memoryview]:
    with open(path, "rb") as fh:
        # Left open on purpose: the views handed out keep the map alive, and it goes with the last of them.
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    if limit is None:
        mm.madvise(mmap.MADV_RANDOM)  # no read-ahead: the payloads of frames not asked for are never read
    view, size, off, unpack, records = memoryview(mm), len(mm), 24, struct.unpack_from, 0
    released = 0
    while off + 16 <= size and (limit is None or records < limit):
        if off - released >= RELEASE_BYTES:
            released = release(mm, released, off)
        records += 1
        caplen = unpack("<I", mm, off + 8)[0]
        rec = off + 16
        off = rec + caplen
        if off > size:
            raise file_error(path, f"damaged: the file ends inside the record at byte {rec - 16}")
        if caplen < 42 or mm[rec + 12] != 0x08 or mm[rec + 13] != 0x00 or mm[rec + 23] != 17:
            continue  # not UDP over IPv4 over Ethernet: not a sensor packet of this rig
        ip = rec + 14
        if unpack(">H", mm, ip + 6)[0] & 0x3FFF:
            if limit is not None:
                raise _Fragmented()
            raise file_error(path, f"an IP fragment at byte {rec - 16} after whole datagrams")
        udp = ip + (mm[ip] & 0x0F) * 4
        length = unpack(">H", mm, udp + 4)[0]
        if length >= 8 and udp + length <= off:
            yield view[udp + 8 : udp + length]
    if limit is None and off != size:
        raise file_error(path, f"damaged: the file ends inside a record header at byte {off}")


def _streams(files: CaptureFiles, info: SensorInfo, fmt: PacketFormat) -> Iterator[tuple[str, bytes]]:
    """(kind, payload) of every lidar/IMU datagram of every file, in recording order; damage raises, naming the
    file, after what came before it (the files after it are not read). Payloads of LCM logs and of the fast pcap
    path are lazy views: only the bytes looked at are read from the file."""
    classify = StreamClassifier(info, fmt)
    lidar, imu = fmt.lidar_packet_size, fmt.imu_packet_size
    kinds = {b"OUSTER_LIDAR": "lidar", b"OUSTER_IMU": "imu"}
    if info.lidar_profile == "OFF":
        kinds.pop(b"OUSTER_LIDAR")
    if info.imu_profile == "OFF":
        kinds.pop(b"OUSTER_IMU")
    for path in files.lidar:
        if files.is_log:
            for channel, data in log_events(path, frozenset(kinds)):
                yield kinds[channel], raw_packet_payload(data, path)
            continue
        fast = _whole_pcap_payloads(path)
        if fast is not None:
            for p in fast:
                n = len(p)
                if n == lidar:
                    yield "lidar", p
                elif n == imu:
                    yield "imu", p
            continue
        datagrams, damage = open_datagrams(path)
        for d in datagrams:
            kind = classify(d)
            if kind is not None:
                yield kind, d.payload
        if damage():
            raise HiscError(damage())


class ScanDecoder:
    """A frame's packets -> Scan (picklable: worker processes decode too)."""

    def __init__(self, info: SensorInfo):
        self.info = info
        self.fmt = make_packet_format(info)
        self.lut = make_xyz_lut(info)

    def __getstate__(self):
        return self.info

    def __setstate__(self, info):
        self.__init__(info)

    def __call__(self, fid: int, packets: list[bytes]) -> Scan | None:
        if not packets:
            return None
        fmt, info = self.fmt, self.info
        slots = {fmt.first_measurement_id(p) // fmt.columns_per_packet for p in packets}
        frame = decode_frame(fmt, info, fid, packets, complete=window_slots(info) <= slots)
        valid = (frame.status & 1) != 0
        if not valid.any():
            return None
        times = np.where(valid, frame.timestamp.astype(np.float64) * NS, np.nan)
        return Scan(fid, float(np.nanmax(times)), times, cartesian(frame.range, self.lut), frame.complete)


class ScanReader:
    """Reads the chosen frames of a capture in one pass over its files."""

    def __init__(self, files: CaptureFiles, info: SensorInfo | None = None):
        self.files = files
        self.info = info or sensor_info(files)
        self.fmt = make_packet_format(self.info)
        self.decoder = ScanDecoder(self.info)
        self.damage: str | None = None

    def read(self, end_times: np.ndarray | None = None, tolerance_s: float | None = None) -> Iterator[Scan]:
        """Frames whose scan-end time lies within `tolerance_s` (default a quarter frame) of one of
        `end_times` (s); every frame when None. A frame whose packets straddle two files is read whole. Damage to
        a file ends the frames after everything before it, and `self.damage` says what happened."""
        for fid, packets in self.read_packets(end_times, tolerance_s):
            scan = self.decoder(fid, packets)
            if scan is not None:
                yield scan

    def read_packets(self, end_times: np.ndarray | None = None, tolerance_s: float | None = None
                     ) -> Iterator[tuple[int, list[bytes]]]:
        """As `read`, the chosen frames' ids and checked lidar packets, not yet decoded."""
        info, fmt = self.info, self.fmt
        period = 1.0 / info.fps
        tol = 0.25 * period if tolerance_s is None else tolerance_s
        wanted = None if end_times is None else np.sort(np.asarray(end_times, np.float64))
        ts_off = fmt.packet_header
        col_period = period / info.columns_per_frame
        decision: dict[int, bool] = {}
        open_frames: dict[int, list[bytes]] = {}
        order: list[int] = []
        try:
            for kind, p in _streams(self.files, info, fmt):
                if kind != "lidar":
                    continue
                fid = fmt.frame_id(p)
                keep = decision.get(fid)
                if keep is None:
                    mid = fmt.first_measurement_id(p)
                    start = struct.unpack_from("<Q", p, ts_off)[0] * NS - mid * col_period
                    if wanted is None:
                        keep = True
                    else:
                        i = np.searchsorted(wanted, start + period - tol)
                        keep = bool(i < len(wanted) and wanted[i] <= start + period + tol)
                    decision[fid] = keep
                    if len(decision) > 64:
                        decision.pop(next(iter(decision)))
                    if keep:
                        open_frames[fid] = []
                        order.append(fid)
                    while len(order) > 2:  # a frame is done when two newer ones have begun
                        done = order.pop(0)
                        yield done, open_frames.pop(done)
                if keep and fid in open_frames:
                    p = bytes(p)
                    if check_lidar(p, fmt, info) is None:
                        open_frames[fid].append(p)
        except HiscError as exc:
            self.damage = str(exc)
        for fid in order:
            yield fid, open_frames.pop(fid)


@dataclass
class ImuData:
    times: np.ndarray  # (N,) s, sensor clock
    accel: np.ndarray  # (N, 3) m/s^2, IMU frame
    gyro: np.ndarray   # (N, 3) rad/s


def read_imu(capture: str | Path, files: CaptureFiles, info: SensorInfo, seconds: float = 10.0) -> ImuData:
    """The IMU samples of a capture's first `seconds`: from its LCM logs when it has them (a simulated or
    device capture keeps IMU packets only there), else from the packet file."""
    from hisc4d.io.lcmlog import LcmLogReader
    from hisc4d.msgs import raw_packet_t

    fmt = make_packet_format(info)
    capture = Path(capture)
    logs = list(files.lidar) if files.is_log else log_files(capture) if capture.is_dir() else []
    ts, acc, gyr = [], [], []

    def add(p: bytes) -> bool:
        if check_imu(p, fmt, info) is not None:
            return False
        t, a, g = imu_samples(p, fmt)
        ts.append(t)
        acc.append(a)
        gyr.append(g)
        return (int(ts[-1][-1]) - int(ts[0][0])) * NS >= seconds

    try:
        for log in logs:
            enough = False
            with LcmLogReader(log) as reader:
                for ev in reader:
                    if ev.channel == "OUSTER_IMU" and add(bytes(raw_packet_t.decode(ev.data).data)):
                        enough = True
                        break
            if enough or reader.damage:
                break  # a damaged file: the samples before it serve, a later file would leave a gap
        else:
            for kind, p in _streams(files, info, fmt):
                if kind == "imu" and add(bytes(p)):
                    break
    except HiscError:
        pass  # damage after the start: the samples before it serve
    if not ts:
        return ImuData(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    return ImuData(np.concatenate(ts).astype(np.float64) * NS, np.concatenate(acc).astype(np.float64),
                   np.concatenate(gyr).astype(np.float64))
