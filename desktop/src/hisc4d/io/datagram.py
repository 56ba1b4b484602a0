"""A UDP payload with the addressing a decoder needs, from a pcap, an LCM log or a socket."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Datagram:
    time_ns: int  # capture or receive time on the host clock
    src_port: int
    dst_port: int
    payload: bytes
    stream: str | None = None  # "lidar" / "imu" when the source already knows (an LCM log's channel)
