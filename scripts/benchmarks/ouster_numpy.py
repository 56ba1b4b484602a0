"""Throughput of the numpy Ouster decoder: checks, frame assembly, range decode and XYZ, one process.

Input: a real single-return OS-2-128 frame (the rig's profile) replayed as a stream of frames whose frame ids
count up, held in memory so that the figure is the decoder's and not the disk's.
"""

from __future__ import annotations

import argparse
import struct
import time
from pathlib import Path

from hisc4d.io.datagram import Datagram
from hisc4d.io.ouster.frames import LidarFrame
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.source import DecodeStats, iter_decode_datagrams
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.io.pcap import PcapReader
from hisc4d.paths import shared_data_dir

SENSOR_POINTS_PER_S = 2_621_440  # OS1-128 at 1024x20 or 2048x10


def stream(pcap: Path, frames: int) -> list[Datagram]:
    with PcapReader(pcap) as r:
        packets = [d for d in r]
    out = []
    for k in range(frames):
        for d in packets:
            p = bytearray(d.payload)
            if len(p) > 48:
                struct.pack_into("<H", p, 2, (struct.unpack_from("<H", p, 2)[0] + k) & 0xFFFF)
            out.append(Datagram(d.time_ns, d.src_port, d.dst_port, bytes(p)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    pcaps = shared_data_dir() / "ouster" / "pcaps"
    info = load_metadata(pcaps / "OS-2-128-U1_v2.3.0_1024x10.json")
    datagrams = stream(pcaps / "OS-2-128-U1_v2.3.0_1024x10.pcap", args.frames)
    lut = make_xyz_lut(info)
    best = float("inf")
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        points = 0
        for item in iter_decode_datagrams(datagrams, info, DecodeStats()):
            if isinstance(item, LidarFrame):
                cartesian(item.range, lut)
                points += item.range.size
        best = min(best, time.perf_counter() - t0)
    rate = points / best
    print(f"numpy decoder: {args.frames} frames of {info.pixels_per_column}x{info.columns_per_frame} "
          f"({info.lidar_profile}), {points / best / 1e6:.1f} M points/s, {rate / SENSOR_POINTS_PER_S:.1f} x the "
          f"sensor's {SENSOR_POINTS_PER_S:,} points/s (best of {args.repeat})")


if __name__ == "__main__":
    main()
