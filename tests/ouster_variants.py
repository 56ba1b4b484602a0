"""Damaged and reordered versions of a real Ouster capture, built from `common/vectors/ouster/batching.json`.

Each variant is a list of operations on the real lb_n3 capture's datagrams; indices count lidar datagrams only.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

from hisc4d.io.pcap import PcapReader, PcapWriter


def load_spec(common_dir: Path) -> dict:
    return json.loads((common_dir / "vectors" / "ouster" / "batching.json").read_text())


def apply_ops(datagrams: list, ops: list[dict], is_lidar) -> list:
    x = list(datagrams)
    for op in ops:
        lidar = [i for i, d in enumerate(x) if is_lidar(d)]  # indices into the list as it is now
        kind = op["op"]
        if kind == "drop":
            gone = {lidar[i] for i in op["lidar"]}
            x = [d for i, d in enumerate(x) if i not in gone]
        elif kind == "drop_from":
            gone = set(lidar[op["lidar"]:])
            x = [d for i, d in enumerate(x) if i not in gone]
        elif kind == "swap":
            a, b = (lidar[i] for i in op["lidar"])
            x[a], x[b] = x[b], x[a]
        elif kind == "move":  # pop, then insert at an index of the shortened list
            p = x.pop(lidar[op["lidar"]])
            x.insert(len(x) if op["to_lidar"] == "end" else lidar[op["to_lidar"]], p)
        elif kind == "move_block":
            block = [x[lidar[i]] for i in op["lidar"]]
            for i in sorted((lidar[i] for i in op["lidar"]), reverse=True):
                x.pop(i)
            at = lidar[op["to_lidar"]]
            x[at:at] = block
        elif kind == "duplicate":
            i = lidar[op["lidar"]]
            x.insert(i + 1, x[i])
        elif kind == "rewrite_frame_id":
            table = {int(k): v for k, v in op["map"].items()}
            for i in lidar:
                t, sp, dp, p = x[i]
                b = bytearray(p)
                struct.pack_into("<H", b, 2, table[struct.unpack_from("<H", b, 2)[0]])
                x[i] = (t, sp, dp, bytes(b))
        elif kind in ("xor_byte", "and_byte"):
            i = lidar[op["lidar"]]
            t, sp, dp, p = x[i]
            b = bytearray(p)
            b[op["byte"]] = b[op["byte"]] ^ op["value"] if kind == "xor_byte" else b[op["byte"]] & op["value"]
            x[i] = (t, sp, dp, bytes(b))
        else:
            raise ValueError(f"unknown variant operation {kind}")
    return x


def build_variants(shared_data: Path, common_dir: Path, out_dir: Path) -> dict[str, Path]:
    spec = load_spec(common_dir)
    source = shared_data / spec["source"]
    with PcapReader(source) as reader:
        original = [(d.time_ns, d.src_port, d.dst_port, d.payload) for d in reader]
    lidar_size = spec["lidar_packet_size"]
    paths = {}
    for v in spec["variants"]:
        path = out_dir / f"{v['name']}.pcap"
        with PcapWriter(path, mtu=v.get("mtu")) as w:
            for t, sp, dp, p in apply_ops(original, v["ops"], lambda d: len(d[3]) == lidar_size):
                w.write(t, sp, dp, p)
        paths[v["name"]] = path
    return paths
