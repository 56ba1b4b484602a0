"""Frame assembly: packets grouped by frame id, late and repeated packets handled, partial frames marked.

Packets are checked and sorted one by one, but a frame's columns are decoded in one vectorised pass when it is
emitted, which is what makes the numpy path fast.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hisc4d.io.ouster.metadata import SensorInfo
from hisc4d.io.ouster.packet_format import Field, PacketFormat

REORDER_WINDOW = 4  # packets of newer frames tolerated before the current frame is given up as partial


@dataclass
class LidarFrame:
    frame_id: int
    range: np.ndarray            # (H, W) uint32 mm, first return
    range2: np.ndarray | None    # (H, W) uint32 mm, second return of dual profiles
    timestamp: np.ndarray        # (W,) uint64 ns
    measurement_id: np.ndarray   # (W,) uint16
    status: np.ndarray           # (W,) uint32, raw
    packets: int
    complete: bool

    @property
    def valid_columns(self) -> int:
        return int(np.count_nonzero(self.status & 1))


@dataclass
class AssemblyStats:
    frames: int = 0
    partial: int = 0
    late: int = 0
    duplicate: int = 0


@dataclass
class _OpenFrame:
    frame_id: int
    packets: list = field(default_factory=list)
    slots: set = field(default_factory=set)


def window_slots(info: SensorInfo) -> frozenset[int]:
    """The packet slots (first column // columns per packet) that the column window covers; a window whose
    last column is before its first wraps past column 0."""
    if info.lidar_profile == "OFF":
        return frozenset()
    cpp, (first, last) = info.columns_per_packet, info.column_window
    slots = -(-info.columns_per_frame // cpp)
    a, b = first // cpp, last // cpp
    return frozenset(s for s in range(slots) if (a <= s <= b if last >= first else s >= a or s <= b))


def _field_values(pixels: np.ndarray, f: Field) -> np.ndarray:
    """Reads one pixel field from (..., pixel_size) bytes as uint32."""
    nbytes = (f.mask.bit_length() + 7) // 8
    raw = np.zeros(pixels.shape[:-1] + (8,), np.uint8)
    avail = min(nbytes, pixels.shape[-1] - f.offset)
    raw[..., :avail] = pixels[..., f.offset : f.offset + avail]
    v = raw.view("<u8")[..., 0] & np.uint64(f.mask)
    v = v >> np.uint64(f.shift) if f.shift >= 0 else v << np.uint64(-f.shift)
    return v.astype(np.uint32)


def decode_frame(fmt: PacketFormat, info: SensorInfo, frame_id: int, packets: list[bytes],
                 complete: bool) -> LidarFrame:
    h, w, cpp = info.pixels_per_column, info.columns_per_frame, fmt.columns_per_packet
    frame = LidarFrame(
        frame_id=frame_id,
        range=np.zeros((h, w), np.uint32),
        range2=np.zeros((h, w), np.uint32) if "RANGE2" in fmt.fields else None,
        timestamp=np.zeros(w, np.uint64),
        measurement_id=np.zeros(w, np.uint16),
        status=np.zeros(w, np.uint32),
        packets=len(packets),
        complete=complete,
    )
    if not packets:
        return frame
    data = np.frombuffer(b"".join(packets), np.uint8).reshape(len(packets), fmt.lidar_packet_size)
    cols = data[:, fmt.packet_header : fmt.packet_header + cpp * fmt.column_size].reshape(-1, fmt.column_size)
    ts = cols[:, 0:8].copy().view("<u8").ravel()
    mid = cols[:, 8:10].copy().view("<u2").ravel()
    if fmt.legacy:
        status = cols[:, -4:].copy().view("<u4").ravel()
    else:
        status = cols[:, 10:12].copy().view("<u2").ravel().astype(np.uint32)
    # Invalid columns are skipped, as ouster-sdk does: they stay all zero.
    keep = np.flatnonzero(((status & 1) != 0) & (mid < w))
    m = mid[keep]
    frame.timestamp[m] = ts[keep]
    frame.measurement_id[m] = m
    frame.status[m] = status[keep]
    pixels = cols[keep, fmt.column_header : fmt.column_header + h * fmt.pixel_size].reshape(len(keep), h, -1)
    frame.range[:, m] = _field_values(pixels, fmt.fields["RANGE"]).T
    if frame.range2 is not None:
        frame.range2[:, m] = _field_values(pixels, fmt.fields["RANGE2"]).T
    return frame


class FrameAssembler:
    """Feed checked lidar packets with `add`; it returns the frames they complete. `flush` at the end."""

    def __init__(self, info: SensorInfo, fmt: PacketFormat, reorder_window: int = REORDER_WINDOW):
        self.info, self.fmt = info, fmt
        self.window = window_slots(info)
        self.reorder_window = reorder_window
        self.stats = AssemblyStats()
        self._current: _OpenFrame | None = None
        self._next: _OpenFrame | None = None
        self._last_emitted: int | None = None

    def add(self, packet: bytes) -> list[LidarFrame]:
        fmt = self.fmt
        fid = fmt.frame_id(packet)
        if self._last_emitted is not None and fmt.frame_id_diff(self._last_emitted, fid) <= 0:
            self.stats.late += 1
            return []
        if self._current is None:
            self._current = _OpenFrame(fid)
        d = fmt.frame_id_diff(self._current.frame_id, fid)
        if d < 0:
            self.stats.late += 1
            return []
        if d == 0:
            self._put(self._current, packet)
            return self._emit(complete=True) if self._is_complete(self._current) else []
        if self._next is not None and self._next.frame_id != fid:
            # A second newer frame: the current one is given up; the newcomer takes its place in the order.
            if fmt.frame_id_diff(self._next.frame_id, fid) < 0:
                frames = self._emit(complete=False, keep_next=True)
                self._current = _OpenFrame(fid)
                self._put(self._current, packet)
                return frames + (self._emit(complete=True) if self._is_complete(self._current) else [])
            return self._emit(complete=False) + self.add(packet)
        if self._next is None:
            self._next = _OpenFrame(fid)
        self._put(self._next, packet)
        if len(self._next.packets) >= self.reorder_window or self._is_complete(self._next):
            return self._emit(complete=False)
        return []

    def flush(self) -> list[LidarFrame]:
        out = []
        while self._current is not None:
            out += self._emit(complete=self._is_complete(self._current))
        return out

    def _put(self, frame: _OpenFrame, packet: bytes) -> None:
        frame.packets.append(packet)
        first = self.fmt.first_measurement_id(packet)
        if first >= self.info.columns_per_frame:
            return  # outside the frame: it fills no slot
        slot = first // self.fmt.columns_per_packet
        if slot in frame.slots:
            self.stats.duplicate += 1
        frame.slots.add(slot)

    def _is_complete(self, frame: _OpenFrame) -> bool:
        return self.window <= frame.slots

    def _emit(self, complete: bool, keep_next: bool = False) -> list[LidarFrame]:
        """Emits the current frame; the waiting one moves up (unless kept waiting), and goes too if it is
        already whole."""
        cur = self._current
        if keep_next:
            self._current = None
        else:
            self._current, self._next = self._next, None
        self._last_emitted = cur.frame_id
        self.stats.frames += 1
        self.stats.partial += not complete
        out = [decode_frame(self.fmt, self.info, cur.frame_id, cur.packets, complete)]
        if self._current is not None and self._is_complete(self._current):
            out += self._emit(complete=True)
        return out
