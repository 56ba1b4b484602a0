"""Seeds of the kept fuzz corpora (device/fuzz/corpus/), cut from the real recordings in shared/data.

    .venv/bin/python tests/tools/make_fuzz_seeds.py
A packets seed is one byte naming the metadata (its index in fuzz_ouster_packets.cpp), then records of
u16 length, u8 stream (0 by port, 1 lidar, 2 IMU) and the datagram.
"""

from __future__ import annotations

import shutil
import struct

from hisc4d.io.pcap import PcapReader
from hisc4d.paths import REPO_ROOT, shared_data_dir

CORPUS = REPO_ROOT / "device" / "fuzz" / "corpus"
# (metadata index, pcap, how many datagrams from the start)
PACKET_SEEDS = [
    (0, "crc_test.pcap", 3),
    (1, "OS-1-32-G_v2.1.1_1024x10.pcap", 2),
    (2, "OS-0-32-U1_v2.2.0_1024x10.pcap", 2),
    (3, "OS-1-128_767798045_1024x10_20230712_120049.pcap", 2),
    (4, "imu_zm_no_lidar.pcap", 3),
    (5, "windowed_frame1.pcap", 2),
]
METADATA_SEEDS = ["crc_test.json", "OS-1-32-G_v2.1.1_1024x10.json", "imu_zm_no_lidar_0.json"]


def main() -> None:
    pcaps = shared_data_dir() / "ouster" / "pcaps"
    out = CORPUS / "fuzz_ouster_packets"
    out.mkdir(parents=True, exist_ok=True)
    for index, name, count in PACKET_SEEDS:
        with PcapReader(pcaps / name) as r:
            datagrams = [d for _, d in zip(range(count), r)]
        blob = bytes([index]) + b"".join(struct.pack("<HB", len(d.payload), 0) + d.payload for d in datagrams)
        (out / f"seed_{name.split('.')[0]}").write_bytes(blob)
    meta = CORPUS / "fuzz_ouster_metadata"
    meta.mkdir(parents=True, exist_ok=True)
    for name in METADATA_SEEDS:
        shutil.copy(pcaps / name, meta / f"seed_{name}")
    for p in (shared_data_dir() / "ouster" / "metadata" / "malformed").glob("*.json"):
        shutil.copy(p, meta / f"seed_malformed_{p.name}")


if __name__ == "__main__":
    main()
