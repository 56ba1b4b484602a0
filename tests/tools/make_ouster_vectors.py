"""Fills in what ouster-sdk 1.0.1, the independent oracle, decodes: the `sdk_frames` of every variant in
common/vectors/ouster/batching.json (whose names, ops and expectations are written by hand) and sdk_decodes.json.

Run once by hand (not in the tests) in an environment with ouster-sdk:
    python -m venv /tmp/osdk && /tmp/osdk/bin/pip install ouster-sdk==1.0.1 dpkt
    PYTHONPATH=desktop/src:tests /tmp/osdk/bin/python tests/tools/make_ouster_vectors.py ../shared/data
Each frame is summarised by its id, valid column count and the SHA-256 of its arrays as ouster-sdk decodes them.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
from ouster.sdk import core, pcap  # noqa: I001  (the oracle, never a dependency of the project)

from ouster_variants import build_variants

ROOT = Path(__file__).resolve().parents[2]
VECTORS = ROOT / "common" / "vectors" / "ouster"
# pcaps without a reference npz, with their metadata
UNREFERENCED = [
    ("OS-1-128_767798045_1024x10_20230712_120049.pcap", "OS-1-128_767798045_1024x10_20230712_120049.json"),
    ("OS-0-128-U1_v2.3.0_1024x10.pcap", "OS-0-128-U1_v2.3.0_1024x10.json"),
    ("OS-2-128-U1_v2.3.0_1024x10.pcap", "OS-2-128-U1_v2.3.0_1024x10.json"),
    ("OS-2-32-U0_v2.0.0_1024x10.pcap", "OS-2-32-U0_v2.0.0_1024x10.json"),
    ("OS-0-32-U1_v2.2.0_1024x10-single-packet.pcap", "OS-0-32-U1_v2.2.0_1024x10.json"),
    ("duplicate_id.pcap", "duplicate_id.json"),
    ("windowed_frame1.pcap", "windowed_frame1_0.json"),
    ("same_ports_legacy.pcap", "same_ports_legacy.1.json"),
    ("same_ports_legacy.pcap", "same_ports_legacy.2.json"),
]


def sha(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def sdk_frames(pcap_path: Path, meta: Path) -> list[dict]:
    src = pcap.PcapScanSource(str(pcap_path), meta=[str(meta)])
    lut = core.XYZLut(src.sensor_info[0], use_extrinsics=False)
    out = []
    for scans in src:
        s = scans[0]
        if s is None or "RANGE" not in s.fields:
            continue
        rng = s.field("RANGE").astype(np.uint32)
        f = {
            "frame_id": int(s.frame_id),
            "valid_columns": int(np.count_nonzero(s.status & 1)),
            "sha256": {
                "range": sha(rng),
                "timestamp": sha(s.timestamp.astype(np.uint64)),
                "measurement_id": sha(s.measurement_id.astype(np.uint16)),
                "status": sha(s.status.astype(np.uint32)),
            },
            "xyz_abs_sum": float(np.abs(lut(s)).sum()),
        }
        if "RANGE2" in s.fields:
            f["sha256"]["range2"] = sha(s.field("RANGE2").astype(np.uint32))
        out.append(f)
    return out


def main(shared: Path) -> None:
    warnings.filterwarnings("ignore")
    spec = json.loads((VECTORS / "batching.json").read_text())
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_variants(shared, ROOT / "common", Path(tmp))
        for v in spec["variants"]:
            v["sdk_frames"] = sdk_frames(paths[v["name"]], shared / spec["meta"])
    (VECTORS / "batching.json").write_text(json.dumps(spec, indent=1) + "\n")
    decodes = []
    for name, meta in UNREFERENCED:
        frames = sdk_frames(shared / "ouster/pcaps" / name, shared / "ouster/pcaps" / meta)
        decodes.append({"pcap": f"ouster/pcaps/{name}", "meta": f"ouster/pcaps/{meta}", "sdk_frames": frames})
    (VECTORS / "sdk_decodes.json").write_text(json.dumps(
        {"about": "Shared pcaps without a reference npz, as ouster-sdk 1.0.1 decodes them.", "decodes": decodes},
        indent=1) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
