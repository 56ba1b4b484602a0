"""A fast walk over the events of an LCM event log: the file is memory-mapped and only each event's 28-byte header
and channel name are read; the payloads of the channels asked for are handed out as views (nothing is copied
until used). SLAM reads a few channels of multi-gigabyte logs: the general reader (lcm.EventLog) copies every
event into a new bytes object, about 20 us an event, most of the keyframe stage's reading time.

Event layout (LCM's eventlog.c, big-endian): u32 sync 0xEDA1DA01, i64 event number, i64 timestamp (us),
i32 channel length, i32 data length, the channel's bytes, the data.
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Iterator
from pathlib import Path

from hisc4d.errors import HiscError, file_error
from hisc4d.msgs import raw_packet_t

SYNC = 0xEDA1DA01
HEADER = struct.Struct(">IqqII")

# raw_packet_t: fingerprint (8), host_mono_ns, host_real_ns, seq (8 each), port (4), source (i32 length with its
# NUL, bytes), nbytes (i32), data
RAW_SOURCE_LENGTH_AT = 36
RELEASE_BYTES = 64 << 20


def log_events(path: Path, channels: frozenset[bytes] | set[bytes]) -> Iterator[tuple[bytes, memoryview]]:
    """(channel, data view) of every event on `channels`, in file order. A truncated or damaged file raises
    HiscError naming it after every whole event before the damage was handed out."""
    path = Path(path)
    with open(path, "rb") as fh:
        size = fh.seek(0, 2)
        if size == 0:
            return
        # Left open on purpose: the views handed out keep the map alive, and it goes with the last of them.
        mm = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
    view, off, events, unpack = memoryview(mm), 0, 0, HEADER.unpack_from
    released = 0
    while off < size:
        if off - released >= RELEASE_BYTES:
            released = release(mm, released, off)
        if off + HEADER.size > size:
            break
        sync, _, _, clen, dlen = unpack(mm, off)
        end = off + HEADER.size + clen + dlen
        if sync != SYNC or end > size:
            break
        start = off + HEADER.size
        channel = mm[start:start + clen]
        if channel in channels:
            yield channel, view[start + clen:end]
        off = end
        events += 1
    if off < size:
        raise HiscError(f"{path}: truncated or damaged after event {events} (byte {off} of {size}); the events "
                        "before it were read")


def release(mm: mmap.mmap, start: int, end: int) -> int:
    """Drops the pages of [start, end) from this process's mapping (they stay in the page cache, and a view into
    them reads them again): a walk over a 20 GB log would otherwise count all of it as resident memory.
    Returns the new start (page-aligned)."""
    end -= end % mmap.PAGESIZE
    if end > start:
        mm.madvise(mmap.MADV_DONTNEED, start, end - start)
    return max(start, end)


def raw_packet_payload(data: memoryview, path: Path) -> memoryview:
    """The datagram inside a raw_packet_t message (its fields before `data` are not decoded)."""
    if len(data) < RAW_SOURCE_LENGTH_AT + 8 or data[:8] != raw_packet_t._get_packed_fingerprint():
        raise file_error(path, f"an event of {len(data)} bytes that is not a raw_packet_t")
    source_len = struct.unpack_from(">i", data, RAW_SOURCE_LENGTH_AT)[0]
    at = RAW_SOURCE_LENGTH_AT + 4 + source_len
    if source_len < 0 or at + 4 > len(data):
        raise file_error(path, "a raw_packet_t with a bad source length")
    n = struct.unpack_from(">i", data, at)[0]
    if n < 0 or at + 4 + n > len(data):
        raise file_error(path, f"a raw_packet_t whose {n} data bytes run past its end")
    return data[at + 4:at + 4 + n]
