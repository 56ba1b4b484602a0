"""UDP datagrams from pcap and pcapng files (dpkt), with IPv4 fragments reassembled.

tcpdump stores a 24 KB Ouster datagram as about 17 IP fragments; ouster-sdk's own pcaps hold whole datagrams.
"""

from __future__ import annotations

import struct
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field
from decimal import Decimal
from pathlib import Path

import dpkt

from hisc4d.errors import file_error
from hisc4d.io.datagram import Datagram

_UDP = 17


@dataclass
class ReassemblyStats:
    reassembled: int = 0
    expired: int = 0
    overlapping: int = 0


class Ipv4Reassembler:
    """Collects fragments per (src, dst, id, protocol); bounded so lost fragments cannot grow memory."""

    def __init__(self, max_pending: int = 64, timeout_ns: int = 2_000_000_000):
        # A datagram whose fragments span more than timeout_ns of capture time is given up: a stale fragment
        # with a reused IP id must not be glued to a new datagram.
        self.max_pending = max_pending
        self.timeout_ns = timeout_ns
        self._pending: OrderedDict[tuple, dict] = OrderedDict()
        self.stats = ReassemblyStats()

    def add(self, key: tuple, offset: int, data: bytes, more: bool, time_ns: int = 0) -> bytes | None:
        entry = self._pending.get(key)
        if entry is not None and time_ns - entry["time"] > self.timeout_ns:
            del self._pending[key]
            self.stats.expired += 1
            entry = None
        if entry is None:
            entry = self._pending[key] = {"pieces": {}, "total": None, "time": time_ns}
        entry["time"] = time_ns
        old = entry["pieces"].get(offset)
        if old is not None and old != data:
            self.stats.overlapping += 1
        entry["pieces"][offset] = data
        if not more:
            entry["total"] = offset + len(data)
        if entry["total"] is not None:
            whole = _assemble(entry["pieces"], entry["total"])
            if whole is not None:
                del self._pending[key]
                self.stats.reassembled += 1
                return whole
        if len(self._pending) > self.max_pending:
            self._pending.popitem(last=False)
            self.stats.expired += 1
        return None

    def flush(self) -> None:
        self.stats.expired += len(self._pending)
        self._pending.clear()


def _assemble(pieces: dict[int, bytes], total: int) -> bytes | None:
    out = bytearray()
    covered = 0
    for offset in sorted(pieces):
        data = pieces[offset]
        if offset > covered:
            return None
        end = offset + len(data)
        if end > covered:
            out += data[covered - offset :]
            covered = end
    if covered < total:
        return None
    return bytes(out[:total])


@dataclass
class PcapStats:
    records: int = 0
    udp_datagrams: int = 0
    skipped: int = 0
    fragments: ReassemblyStats = field(default_factory=ReassemblyStats)


_PCAP_MAGICS = {  # magic -> (byte order, ticks per second)
    0xA1B2C3D4: ("<", 1_000_000),
    0xA1B23C4D: ("<", 1_000_000_000),
    0xD4C3B2A1: (">", 1_000_000),
    0x4D3CB2A1: (">", 1_000_000_000),
}


def _classic_records(fh, path, order: str, ticks: int, stats) -> Iterator[tuple[int, bytes]]:
    """Records of a classic pcap; a record cut short is damage, not a short packet (dpkt would hide it)."""
    while True:
        head = fh.read(16)
        if not head:
            return
        if len(head) < 16:
            raise file_error(path, f"damaged after record {stats.records}: the file ends inside a record header")
        sec, frac, caplen, _ = struct.unpack(order + "IIII", head)
        if caplen > 0x40000:
            raise file_error(path, f"damaged after record {stats.records}: record claims {caplen} bytes")
        buf = fh.read(caplen)
        if len(buf) < caplen:
            raise file_error(path, f"damaged after record {stats.records}: the file ends inside a record "
                                   f"({len(buf)} of {caplen} bytes)")
        yield sec * 1_000_000_000 + frac * (1_000_000_000 // ticks), buf


def _open_pcapng(fh, path):
    try:
        return dpkt.pcapng.Reader(fh)
    except (ValueError, dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError) as exc:
        raise file_error(path, f"not a readable pcapng file ({exc})") from None


def _pcapng_records(reader, path) -> Iterator[tuple[int, bytes]]:
    records = iter(reader)
    while True:
        try:
            ts, buf = next(records)
        except StopIteration:
            return
        except (dpkt.dpkt.NeedData, dpkt.dpkt.UnpackError, struct.error, ValueError) as exc:
            raise file_error(path, f"damaged pcapng block ({exc})") from None
        yield _to_ns(ts), buf


class PcapReader:
    """Iterates the UDP datagrams of a capture file; `stats` says what was skipped or lost."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.stats = PcapStats()
        self._reassembler = Ipv4Reassembler()
        self.stats.fragments = self._reassembler.stats
        try:
            self._fh = open(self.path, "rb")
        except OSError as exc:
            raise file_error(self.path, f"cannot be opened ({exc.strerror})") from None
        head = self._fh.read(24)
        magic = struct.unpack("<I", head[:4])[0] if len(head) >= 4 else None
        self._fh.seek(0)
        if magic in _PCAP_MAGICS:
            if len(head) < 24:
                raise file_error(self.path, "damaged: the pcap file header is cut short")
            order, ticks = _PCAP_MAGICS[magic]
            self._linktype = struct.unpack(order + "I", head[20:24])[0] & 0x0FFFFFFF
            self._fh.seek(24)
            self._records = _classic_records(self._fh, self.path, order, ticks, self.stats)
        elif magic == 0x0A0D0D0A:
            reader = _open_pcapng(self._fh, self.path)
            self._linktype = reader.datalink()
            self._records = _pcapng_records(reader, self.path)
        else:
            raise file_error(self.path, "not a pcap or pcapng file")

    def close(self) -> None:
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __iter__(self) -> Iterator[Datagram]:
        for time_ns, buf in self._records:
            self.stats.records += 1
            dgram = self._parse_record(buf, time_ns)
            if dgram is not None:
                self.stats.udp_datagrams += 1
                yield dgram
        self._reassembler.flush()

    def _parse_record(self, buf: bytes, time_ns: int) -> Datagram | None:
        lt = self._linktype
        if lt == dpkt.pcap.DLT_EN10MB:
            off, ethertype = 12, _be16(buf, 12)
            while ethertype in (0x8100, 0x88A8) and len(buf) >= off + 6:
                off += 4
                ethertype = _be16(buf, off)
            if ethertype in (0x0800, 0x86DD):
                return self._parse_ip(buf[off + 2 :], time_ns)
        elif lt == dpkt.pcap.DLT_LINUX_SLL:
            return self._parse_ip(buf[16:], time_ns)
        elif lt == 276:  # LINUX_SLL2
            return self._parse_ip(buf[20:], time_ns)
        elif lt == dpkt.pcap.DLT_NULL:
            return self._parse_ip(buf[4:], time_ns)
        elif lt in (dpkt.pcap.DLT_RAW, 101, 228, 229):
            return self._parse_ip(buf, time_ns)
        self.stats.skipped += 1
        return None

    def _parse_ip(self, d: bytes, time_ns: int) -> Datagram | None:
        if not d:
            self.stats.skipped += 1
            return None
        version = d[0] >> 4
        if version == 6:
            if len(d) < 40 or d[6] != _UDP:
                self.stats.skipped += 1
                return None
            length = min(_be16(d, 4), len(d) - 40)
            return self._udp(d[40 : 40 + length], time_ns)
        if version != 4 or len(d) < 20:
            self.stats.skipped += 1
            return None
        ihl = (d[0] & 0x0F) * 4
        total = _be16(d, 2)
        if ihl < 20 or total < ihl or len(d) < ihl or d[9] != _UDP:
            self.stats.skipped += 1
            return None
        body = d[ihl : min(total, len(d))]
        flags_offset = _be16(d, 6)
        more = bool(flags_offset & 0x2000)
        offset = (flags_offset & 0x1FFF) * 8
        if not more and offset == 0:
            return self._udp(body, time_ns)
        key = (d[12:16], d[16:20], _be16(d, 4), d[9])
        whole = self._reassembler.add(key, offset, body, more, time_ns)
        return None if whole is None else self._udp(whole, time_ns)

    def _udp(self, d: bytes, time_ns: int) -> Datagram | None:
        if len(d) < 8:
            self.stats.skipped += 1
            return None
        src, dst, length = struct.unpack_from(">HHH", d, 0)
        if length < 8 or length > len(d):
            self.stats.skipped += 1
            return None
        return Datagram(time_ns=time_ns, src_port=src, dst_port=dst, payload=bytes(d[8:length]))


def _to_ns(ts) -> int:
    """dpkt gives a Decimal for nanosecond pcaps and a float (microsecond resolution) otherwise."""
    if isinstance(ts, Decimal):
        return int(ts * 1_000_000_000)
    return int(round(float(ts) * 1e6)) * 1000


def _be16(b: bytes, off: int) -> int:
    return (b[off] << 8) | b[off + 1]


class PcapWriter:
    """Writes UDP datagrams as Ethernet/IPv4 records; `mtu` splits large ones into IP fragments as a
    tcpdump capture of a real sensor holds them."""

    def __init__(self, path: str | Path, mtu: int | None = None, src_ip: str = "169.254.0.2",
                 dst_ip: str = "169.254.0.1"):
        self.path = Path(path)
        self._fh = open(self.path, "wb")
        self._writer = dpkt.pcap.Writer(self._fh, snaplen=65535, linktype=dpkt.pcap.DLT_EN10MB, nano=True)
        self.mtu = mtu
        self._src = bytes(int(x) for x in src_ip.split("."))
        self._dst = bytes(int(x) for x in dst_ip.split("."))
        self._ip_id = 0

    def write(self, time_ns: int, src_port: int, dst_port: int, payload: bytes) -> None:
        udp = struct.pack(">HHHH", src_port, dst_port, 8 + len(payload), 0) + payload
        self._ip_id = (self._ip_id + 1) & 0xFFFF
        step = len(udp) if self.mtu is None else (self.mtu - 20) // 8 * 8
        for offset in range(0, len(udp), step):
            chunk = udp[offset : offset + step]
            more = offset + step < len(udp)
            flags = (0x2000 if more else 0) | (offset // 8)
            header = struct.pack(">BBHHHBBH4s4s", 0x45, 0, 20 + len(chunk), self._ip_id, flags, 64, _UDP, 0,
                                 self._src, self._dst)
            frame = b"\x00\x00\x00\x00\x00\x01" + b"\x00\x00\x00\x00\x00\x02" + b"\x08\x00" + header + chunk
            self._writer.writepkt_time(frame, Decimal(time_ns) / Decimal(1_000_000_000))

    def close(self) -> None:
        self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
