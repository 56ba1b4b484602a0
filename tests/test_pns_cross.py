"""The C++ and Python PN Studio decoders agree, field by field, on every shared vector and on thousands of damaged
datagrams; and the shared vectors are what tests/tools/make_pns_vectors.py makes from the documented layouts."""

from __future__ import annotations

import importlib.util
import json
import random
import subprocess
from pathlib import Path

import pytest

from hisc4d.mocap.pns_datagram import PnsAssembler, PnsPacket, Reject

TOOLS = Path(__file__).resolve().parent / "tools"


@pytest.fixture(scope="module")
def vectors(common_dir):
    return json.loads((common_dir / "vectors" / "pnstudio" / "datagrams.json").read_text())


def number(v: float):
    if v != v:
        return "-nan" if str(v).startswith("-") else "nan"
    return {float("inf"): "inf", float("-inf"): "-inf"}.get(v, v)


def py_dump(datagrams: list[bytes]) -> dict:
    """What hisc-pns-dump prints, made with the Python decoder."""
    a = PnsAssembler()
    results, frames = [], []
    for d in datagrams:
        r = a.add(d)
        if isinstance(r, PnsPacket):
            h = r.header
            results.append("frame")
            frames.append({
                "form": h.form.value, "version": list(h.version) if h.version else None, "data_count": h.data_count,
                "with_displacement": h.with_displacement, "with_reference": h.with_reference,
                "avatar_index": h.avatar_index, "avatar_name": h.avatar_name, "frame_index": h.frame_index,
                "values_hex": r.values.astype("<f4").tobytes().hex()})
        else:
            results.append("pending" if r is None else r.value)
    return {"datagrams": len(datagrams), "results": results, "frames": frames,
            "rejects": {r.value: n for r, n in a.rejects.items() if n}, "pending": a.pending}


def cpp_dump(bin_dir: Path, datagrams: list[bytes], tmp: Path) -> dict:
    path = tmp / "datagrams.hex"
    path.write_text("# one datagram per line\n" + "".join((d.hex() or "-") + "\n" for d in datagrams))
    run = subprocess.run([str(bin_dir / "hisc-pns-dump"), str(path)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    for f in out["frames"]:
        f.pop("values")  # the same as values_hex, which is exact
    return out


def test_every_vector_decodes_the_same_in_cpp_and_python(vectors, bin_dir, tmp_path):
    for case in vectors["cases"]:
        datagrams = [bytes.fromhex(d) for d in case["datagrams"]]
        cpp, py = cpp_dump(bin_dir, datagrams, tmp_path), py_dump(datagrams)
        assert cpp == py, case["name"]
        assert cpp["results"] == case["results"] and cpp["rejects"] == case["rejects"], case["name"]


def test_the_dump_prints_values_as_numbers(vectors, bin_dir, tmp_path):
    case = next(c for c in vectors["cases"] if c["name"] == "text_number_spellings")
    path = tmp_path / "one.hex"
    path.write_text(case["datagrams"][0] + "\n")
    run = subprocess.run([str(bin_dir / "hisc-pns-dump"), str(path)], capture_output=True, text=True)
    assert json.loads(run.stdout)["frames"][0]["values"] == case["frames"][0]["values"]


def damaged(vectors, count: int, seed: int) -> list[bytes]:
    rng = random.Random(seed)
    pool = [bytes.fromhex(d) for c in vectors["cases"] for d in c["datagrams"]]
    out = []
    for _ in range(count):
        m = bytearray(rng.choice(pool))
        for _ in range(rng.randrange(1, 4)):
            op = rng.randrange(5)
            if op == 0 and m:
                m[rng.randrange(len(m))] ^= 1 << rng.randrange(8)
            elif op == 1:
                del m[rng.randrange(len(m) + 1):]
            elif op == 2:
                m += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 9)))
            elif op == 3 and len(m) > 64:  # split it where a host might
                cut = rng.randrange(64, len(m))
                out.append(bytes(m[:cut]))
                m = m[cut:]
            elif op == 4 and m:
                m[rng.randrange(len(m))] = rng.choice(b" \t\n|.-+eE0123456789#\0\xff\xdd\xee")
        out.append(bytes(m))
    return out


def test_damaged_datagrams_decode_the_same_in_cpp_and_python(vectors, bin_dir, tmp_path):
    datagrams = damaged(vectors, 3000, seed=2024)
    cpp, py = cpp_dump(bin_dir, datagrams, tmp_path), py_dump(datagrams)
    assert cpp["results"] == py["results"]
    assert cpp["rejects"] == py["rejects"] and cpp["frames"] == py["frames"]
    seen = set(py["results"])
    assert {"frame", "pending"} | {r.value for r in Reject if r is not Reject.INCOMPLETE} <= seen


def test_dump_help_and_errors(bin_dir, tmp_path):
    run = subprocess.run([str(bin_dir / "hisc-pns-dump"), "--help"], capture_output=True, text=True)
    assert run.returncode == 0 and "one per line" in run.stdout
    bad = tmp_path / "bad.hex"
    bad.write_text("ffd\n")
    run = subprocess.run([str(bin_dir / "hisc-pns-dump"), str(bad)], capture_output=True, text=True)
    assert run.returncode == 2
    assert run.stderr == f"hisc-pns-dump: error: {bad}: line 1: odd number of hex digits\n"
    raw = tmp_path / "one.bin"
    raw.write_bytes(b"0 A 1.5 ||")
    run = subprocess.run([str(bin_dir / "hisc-pns-dump"), "--raw", str(raw)], capture_output=True, text=True)
    assert json.loads(run.stdout)["frames"][0]["values"] == [1.5]


def test_vectors_are_what_the_generator_makes(common_dir, shared_data, tmp_path):
    spec = importlib.util.spec_from_file_location("make_pns_vectors", TOOLS / "make_pns_vectors.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    out = tmp_path / "datagrams.json"
    assert tool.main([str(shared_data), "-o", str(out)]) == 0
    assert out.read_text() == (common_dir / "vectors" / "pnstudio" / "datagrams.json").read_text()
