"""Mutated real inputs (bounded, seeded): the numpy decoder either decodes or refuses with one clear line, and
never raises anything else. The C++ side runs libFuzzer on the same parsers (device/fuzz)."""

from __future__ import annotations

import json
import random
import warnings

import pytest

from hisc4d.errors import HiscError
from hisc4d.io.datagram import Datagram
from hisc4d.io.ouster.metadata import load_metadata, parse_metadata
from hisc4d.io.ouster.source import DecodeStats, iter_decode_datagrams
from hisc4d.io.ouster.xyz import cartesian, make_xyz_lut
from hisc4d.io.pcap import PcapReader
from hisc4d.paths import shared_data_dir

PCAPS = shared_data_dir() / "ouster" / "pcaps"
ODD_VALUES = [None, True, -1, 0, 2**70, 1e308, 1e400, float("nan"), "", "x" * 100, [], {}, [1.5] * 3, 0.5]


def _mutate_doc(doc, rng: random.Random):
    """One structural edit somewhere in the JSON tree: drop a key, or put an odd value in its place."""
    node = doc
    while isinstance(node, (dict, list)) and node and rng.random() < 0.7:
        key = rng.choice(list(node)) if isinstance(node, dict) else rng.randrange(len(node))
        if not isinstance(node[key], (dict, list)) or rng.random() < 0.3:
            if isinstance(node, dict) and rng.random() < 0.4:
                del node[key]
            else:
                node[key] = rng.choice(ODD_VALUES)
            return
        node = node[key]


@pytest.mark.parametrize("name", ["crc_test.json", "OS-1-32-G_v2.1.1_1024x10.json", "imu_zm_no_lidar_0.json"])
def test_mutated_metadata_never_crashes(name):
    text = (PCAPS / name).read_text()
    rng = random.Random(name)
    for i in range(200):
        if i % 3 == 0:  # byte-level damage
            b = bytearray(text.encode())
            for _ in range(rng.randint(1, 8)):
                b[rng.randrange(len(b))] = rng.randrange(256)
            candidate = b.decode("utf-8", "replace")
        else:
            doc = json.loads(text)
            for _ in range(rng.randint(1, 3)):
                _mutate_doc(doc, rng)
            candidate = json.dumps(doc)
        try:
            info = parse_metadata(candidate, "mutated.json")
            if info.columns_per_frame * info.pixels_per_column <= 4096 * 128:
                with warnings.catch_warnings():
                    warnings.simplefilter("error")  # an accepted file must give finite points
                    make_xyz_lut(info)
        except HiscError as exc:
            assert "\n" not in str(exc) and str(exc).startswith("mutated.json: ")


@pytest.mark.parametrize("pcap, meta", [("crc_test.pcap", "crc_test.json"),
                                        ("OS-1-32-G_v2.1.1_1024x10.pcap", "OS-1-32-G_v2.1.1_1024x10.json"),
                                        ("imu_zm_no_lidar.pcap", "imu_zm_no_lidar_0.json")])
def test_mutated_packets_never_crash(pcap, meta):
    info = load_metadata(PCAPS / meta)
    lut = make_xyz_lut(info)
    with PcapReader(PCAPS / pcap) as r:
        original = list(r)
    rng = random.Random(pcap)
    for _ in range(25):
        stream = []
        for d in original:
            p = bytearray(d.payload)
            roll = rng.random()
            if roll < 0.1:
                p = p[: rng.randrange(len(p) + 1)]
            elif roll < 0.2:
                p += bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
            elif roll < 0.5:
                for _ in range(rng.randint(1, 20)):
                    p[rng.randrange(len(p))] = rng.randrange(256)
            stream.append(Datagram(d.time_ns, d.src_port, d.dst_port, bytes(p)))
            if rng.random() < 0.05:
                stream.append(stream[rng.randrange(len(stream))])
        rng.shuffle(stream) if rng.random() < 0.3 else None
        stats = DecodeStats()
        for item in iter_decode_datagrams(stream, info, stats):
            if hasattr(item, "range"):
                cartesian(item.range, lut)
        assert stats.datagrams == len(stream)
