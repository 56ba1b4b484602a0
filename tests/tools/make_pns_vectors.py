"""Writes common/vectors/pnstudio/datagrams.json: PN Studio / Axis Studio broadcast datagrams built byte by byte
from the layouts in docs/pnstudio.md, with the values each decoder must read from them.

Nothing here uses the project's decoders: headers are packed with `struct` from the documented offsets, the floats
are the values the datagrams were built from (float32), and text numbers are converted the documented way
(decimal -> nearest double -> nearest float32). Real values come from shared/data/mocap/axis_neuron_2frames.bvh,
frame 0 and 1, read here with a few lines of text handling.

    .venv/bin/python tests/tools/make_pns_vectors.py [SHARED_DATA] [-o OUT.json]

tests/test_pns_cross.py checks that the committed file is what this script makes.
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "common" / "vectors" / "pnstudio" / "datagrams.json"

START, END = 0xDDFF, 0xEEFF
CURRENT_VERSION = (1, 1, 0, 0)  # major, minor, revision, build: what Axis Neuron 3.8 / Axis Studio send
LEGACY_VERSION = (1, 0, 0, 2)
SPLIT_FIRST = 1472  # the largest UDP payload in one 1500-byte Ethernet frame
MAX_COUNT = 4096
SPECIAL_BITS = {"nan": 0x7FC00000, "-nan": 0xFFC00000, "inf": 0x7F800000, "-inf": 0xFF800000}


def current_header(count, disp, ref, index, name: bytes, frame, version=CURRENT_VERSION, start=START, end=END,
                   reserved=(0, 0, 0)) -> bytes:
    """0 u16 token, 2 u8 build/revision/minor/major, 6 u16 count, 8 u8 disp, 9 u8 ref, 10 u32 index,
    14 char[32] name, 46 u32 frame index, 50 3 x u32 reserved, 62 u16 token."""
    major, minor, revision, build = version
    h = struct.pack("<H4BHBBI32sI3IH", start, build, revision, minor, major, count, disp, ref, index,
                    name.ljust(32, b"\0"), frame, *reserved, end)
    assert len(h) == 64
    return h


def legacy_header(count, disp, ref, index, name: bytes, version=LEGACY_VERSION, start=START, end=END) -> bytes:
    """0 u16 token, 2 u8 build/revision/minor/major, 6 u32 count, 10 u32 disp, 14 u32 ref, 18 u32 index,
    22 char[32] name, 54 2 x u32 reserved, 62 u16 token."""
    major, minor, revision, build = version
    h = struct.pack("<H4BIIII32sIIH", start, build, revision, minor, major, count, disp, ref, index,
                    name.ljust(32, b"\0"), 0, 0, end)
    assert len(h) == 64
    return h


def f32(values) -> np.ndarray:
    return np.asarray(values, dtype="<f4")


def number(v: np.float32):
    if np.isnan(v):
        return "-nan" if np.signbit(v) else "nan"
    if np.isinf(v):
        return "-inf" if v < 0 else "inf"
    return float(v)


def frame(form, values, index, name: str, *, version=None, disp=None, ref=None, frame_index=None) -> dict:
    v = f32(values)
    return {"form": form, "version": list(version) if version else None, "data_count": int(v.size),
            "with_displacement": disp, "with_reference": ref, "avatar_index": index, "avatar_name": name,
            "frame_index": frame_index, "values": [number(x) for x in v], "values_hex": v.tobytes().hex()}


def binary(values, index, name: str, frame_index, disp=True, ref=False, version=CURRENT_VERSION):
    """A whole current-header frame and its expected decode."""
    v = f32(values)
    data = current_header(v.size, int(disp), int(ref), index, name.encode(), frame_index, version) + v.tobytes()
    return data, frame("binary", v, index, name, version=version, disp=disp, ref=ref, frame_index=frame_index)


def legacy(values, index, name: str, disp=True, ref=False, version=LEGACY_VERSION):
    v = f32(values)
    data = legacy_header(v.size, int(disp), int(ref), index, name.encode(), version) + v.tobytes()
    return data, frame("binary_legacy", v, index, name, version=version, disp=disp, ref=ref)


def split(data: bytes, first: int = SPLIT_FIRST) -> list[bytes]:
    return [data[i:i + first] for i in range(0, len(data), first)]


def text_value(token: str) -> np.float32:
    """Decimal -> nearest double -> nearest float32; the non-finite spellings of docs/pnstudio.md."""
    t = token.lower()
    sign = -1.0 if t.startswith("-") else 1.0
    body = t.lstrip("+-")
    if body.startswith("nan") or body.startswith("1.#ind") or body.startswith("1.#qnan") or body.startswith("1.#snan"):
        return np.uint32(SPECIAL_BITS["-nan" if sign < 0 else "nan"]).view(np.float32)
    if body in ("inf", "infinity") or body.startswith("1.#inf"):
        return np.float32(sign * np.inf)
    with np.errstate(over="ignore"):
        return np.float32(float(token))


def text(index: int, name: str, tokens: list[str], *, lead="", sep=" ", tail="") -> tuple[bytes, dict]:
    data = f"{lead}{index}{sep}{name}{sep}{sep.join(tokens)} ||{tail}".encode()
    return data, frame("text", [text_value(t) for t in tokens], index, name)


def case(name, about, datagrams, results, frames=(), rejects=None) -> dict:
    assert len(datagrams) == len(results)
    return {"name": name, "about": about, "datagrams": [d.hex() for d in datagrams], "results": results,
            "frames": list(frames), "rejects": rejects or {}}


def axis_frames(shared: Path) -> tuple[list[list[str]], int]:
    """The motion lines of the real Axis Neuron file, as its own tokens, and its joint count."""
    lines = (shared / "mocap" / "axis_neuron_2frames.bvh").read_text().splitlines()
    joints = sum(1 for ln in lines if ln.split()[:1] in (["ROOT"], ["JOINT"]))
    start = next(i for i, ln in enumerate(lines) if ln.startswith("Frame Time:")) + 1
    return [ln.split() for ln in lines[start:] if ln.strip()], joints


def build(shared: Path) -> dict:
    tokens, joints = axis_frames(shared)
    assert joints == 59 and all(len(t) == 6 * joints for t in tokens)
    f0 = f32([float(t) for t in tokens[0]])
    f1 = f32([float(t) for t in tokens[1]])
    # Without displacement: the hips' position and rotation, then the rotation of every other joint.
    no_disp = np.concatenate([f0[:6], f0.reshape(joints, 6)[1:, 3:].ravel()])
    reference = f32([12.5, 0.0, -30.25, 90.0, 0.0, 0.0])
    cases = []

    d, fr = binary(f0, 0, "Avatar00", 0)
    cases.append(case("real_frame0_disp", "frame 0 of axis_neuron_2frames.bvh with displacement, 59 x 6 = 354 "
                      "floats, whole in one 1480-byte datagram", [d], ["frame"], [fr]))
    cases.append(case("real_frame0_split", "the same frame as Axis sends it over a 1500-byte MTU: 1472 bytes "
                      "(header + 352 floats), then an 8-byte continuation (2 floats)", split(d),
                      ["pending", "frame"], [fr]))
    d, fr = binary(no_disp, 0, "Avatar00", 17, disp=False)
    cases.append(case("real_frame0_no_disp", "frame 0 without displacement: hips 6 floats + 58 x 3 = 180",
                      [d], ["frame"], [fr]))
    d, fr = binary(np.concatenate([reference, f1]), 0, "Avatar00", 18, ref=True)
    cases.append(case("real_frame1_disp_reference", "frame 1 with displacement and the 6 reference floats first: "
                      "360 floats, 1504 bytes, split", split(d), ["pending", "frame"], [fr]))
    d, fr = binary(np.concatenate([reference, no_disp]), 0, "Avatar00", 19, disp=False, ref=True)
    cases.append(case("real_frame0_no_disp_reference", "reference + no displacement: 186 floats", [d], ["frame"],
                      [fr]))
    d, fr = legacy(f1, 0, "Avatar00")
    cases.append(case("legacy_disp", "the older header (version 1.0.0.2: u32 count and u32 BOOL flags, no frame "
                      "index) with frame 1, 354 floats", [d], ["frame"], [fr]))
    d, fr = legacy(np.concatenate([reference, no_disp]), 3, "Legacy3", disp=False, ref=True, version=(1, 0, 0, 3))
    parts = split(d, 100)
    cases.append(case("legacy_no_disp_reference_split", "older header, version 1.0.0.3, reference, no "
                      "displacement, 808 bytes in datagrams of 100", parts, ["pending"] * (len(parts) - 1) + ["frame"],
                      [fr]))

    a, fa = binary(f0, 0, "Avatar00", 1200)
    b, fb = binary(f1, 1, "Avatar01", 1200)
    cases.append(case("two_performers", "two suits on one port: avatar 0 then avatar 1 of the same frame index",
                      [a, b], ["frame", "frame"], [fa, fb]))
    cases.append(case("two_performers_split", "both performers' frames split, one after the other",
                      split(a) + split(b), ["pending", "frame", "pending", "frame"], [fa, fb]))
    d, fr = binary(f0, 0, "Avatar00", 5)
    cases.append(case("split_header_alone", "a first part of the 64 header bytes alone, then all the floats",
                      [d[:64], d[64:]], ["pending", "frame"], [fr]))
    cases.append(case("split_three", "one frame in three datagrams, continuations at any byte, not only at a "
                      "float boundary", [d[:700], d[700:1001], d[1001:]], ["pending", "pending", "frame"], [fr]))
    v = f0.copy()
    v[352] = np.uint32(0x4000DDFF).view(np.float32)  # its bytes FF DD 00 40 open the continuation
    d, fr = binary(v, 0, "Avatar00", 6)
    cases.append(case("continuation_starting_like_a_token", "the continuation's first float has the bytes "
                      "FF DD: without the end token at 62 it is still a continuation", split(d),
                      ["pending", "frame"], [fr]))

    name = "Ана-张三".encode()
    d = current_header(6, 1, 0, 7, name + b"\0junk", 3) + f32([1, 2, 3, 4, 5, 6]).tobytes()
    cases.append(case("utf8_name_junk_after_nul", "a UTF-8 name; the bytes after its NUL are ignored", [d],
                      ["frame"], [frame("binary", [1, 2, 3, 4, 5, 6], 7, name.decode(), version=CURRENT_VERSION,
                                        disp=True, ref=False, frame_index=3)]))
    name32 = "P" * 32
    d, fr = binary(f32(np.arange(12) * 0.5 - 3), 4294967295, name32, 4294967295, version=(2, 7, 1, 9))
    cases.append(case("name_32_bytes_max_fields", "a 32-byte name with no NUL, the largest index and frame "
                      "index, an unknown newer version 2.7.1.9 (read with the current layout)", [d], ["frame"],
                      [fr]))

    d, fr = text(0, "Avatar00", tokens[0])
    cases.append(case("text_real_frame0", "the string form of frame 0: the file's own 6-decimal tokens", [d],
                      ["frame"], [fr]))
    d1, fr1 = text(0, "Avatar00", tokens[1], tail="\r\n")
    d2, fr2 = text(1, "Avatar01", tokens[0], lead="\n", sep="  \t", tail="\n")
    cases.append(case("text_two_performers", "two performers in string form, with a line ending, leading "
                      "whitespace and runs of spaces and tabs", [d1, d2], ["frame", "frame"], [fr1, fr2]))
    special = ["+1.5", ".5", "5.", "-0", "1E-3", "1e39", "-1e39", "1e-50", "1e-40", "3.4028235e38",
               "3.4028236e38", "nan", "-nan", "inf", "-inf", "Infinity", "NaN(ind)", "-nan(ind)", "-1.#IND00",
               "1.#INF00", "1.#QNAN0", "0.1", "16777217", "0.000001"]
    d, fr = text(3, "Perf_3", special)
    cases.append(case("text_number_spellings", "every number spelling the text grammar accepts, rounded "
                      "decimal -> double -> float32; overflow to inf, underflow to 0 and subnormals", [d],
                      ["frame"], [fr]))
    d = b"5 Tight 1.0 2.5||"
    cases.append(case("text_terminator_attached", "the terminator right after the last number", [d], ["frame"],
                      [frame("text", [1.0, 2.5], 5, "Tight")]))

    hdr = current_header(354, 1, 0, 0, b"Avatar00", 9)
    whole = hdr + f0.tobytes()
    lg = legacy_header(354, 1, 0, 0, b"Avatar00")
    bad = [
        ("empty", "no bytes", b"", "truncated"),
        ("one_byte", "one byte", b"\xff", "truncated"),
        ("header_cut", "the start token and 40 bytes of header", hdr[:40], "truncated"),
        ("wrong_start_token", "FE DD instead of FF DD", b"\xfe" + whole[1:], "bad_token"),
        ("not_pns", "an unrelated datagram", b"hello, world", "bad_token"),
        ("orphan_continuation", "float bytes with no first part before them", f0[:8].tobytes(), "bad_token"),
        ("wrong_end_token", "the end token 0xEEFE", hdr[:62] + b"\xfe\xee" + whole[64:], "bad_token"),
        ("count_zero", "data count 0", current_header(0, 1, 0, 0, b"A", 0), "bad_count"),
        ("count_too_large", f"data count {MAX_COUNT + 1} (more than {MAX_COUNT})",
         current_header(MAX_COUNT + 1, 1, 0, 0, b"A", 0) + bytes(4 * (MAX_COUNT + 1)), "bad_count"),
        ("legacy_count_huge", "older header, u32 count 0x00010162",
         legacy_header(0x10162, 1, 0, 0, b"A") + f0.tobytes(), "bad_count"),
        ("flag_two", "with displacement = 2", current_header(354, 2, 0, 0, b"A", 0) + f0.tobytes(), "bad_flags"),
        ("legacy_flag_256", "older header, with reference = 0x100",
         legacy_header(354, 1, 0x100, 0, b"A") + f0.tobytes(), "bad_flags"),
        ("oversized", "a whole frame and 4 more bytes", whole + b"\0\0\0\0", "oversized"),
        ("legacy_oversized", "older header with one float too many", lg + f0.tobytes() + b"\0" * 4, "oversized"),
        ("text_no_terminator", "no || at the end", b"0 Avatar00 1.0 2.0", "bad_text"),
        ("text_bad_number", "1.2.3 is not a number", b"0 Avatar00 1.0 1.2.3 ||", "bad_text"),
        ("text_hex_number", "0x10 is not in the grammar", b"0 Avatar00 0x10 ||", "bad_text"),
        ("text_underscore", "1_000 is not in the grammar", b"0 Avatar00 1_000 ||", "bad_text"),
        ("text_index_only", "an index and nothing else", b"0 ||", "bad_text"),
        ("text_after_terminator", "bytes after ||", b"0 Avatar00 1.0 || 1 B 2.0 ||", "bad_text"),
        ("text_index_too_large", "index 4294967296", b"4294967296 A 1.0 ||", "bad_text"),
        ("text_name_too_long", "a 33-byte name", b"0 " + b"N" * 33 + b" 1.0 ||", "bad_text"),
        ("text_nul_in_name", "a NUL inside the name", b"0 Ava\0tar 1.0 ||", "bad_text"),
        ("text_no_values", "no numbers", b"0 Avatar00 ||", "bad_count"),
        ("text_too_many_values", f"{MAX_COUNT + 1} numbers",
         b"0 A " + b" ".join([b"0"] * (MAX_COUNT + 1)) + b" ||", "bad_count"),
    ]
    for name, about, data, reason in bad:
        cases.append(case(name, about, [data], [reason], rejects={reason: 1}))

    a, fa = binary(f0, 0, "Avatar00", 30)
    b, fb = binary(f1, 1, "Avatar01", 30)
    cases.append(case("split_overshoot", "a continuation longer than what the frame still needs: both dropped",
                      [a[:SPLIT_FIRST], a[SPLIT_FIRST:] + b"\0\0\0\0"], ["pending", "oversized"],
                      rejects={"oversized": 1}))
    cases.append(case("split_interrupted", "a first part, then a whole frame: the unfinished one is counted "
                      "incomplete", [a[:SPLIT_FIRST], b], ["pending", "frame"], [fb], rejects={"incomplete": 1}))
    cases.append(case("split_interrupted_by_bad_header", "a first part, then a header with a bad count",
                      [a[:SPLIT_FIRST], current_header(0, 1, 0, 0, b"A", 0)], ["pending", "bad_count"],
                      rejects={"incomplete": 1, "bad_count": 1}))
    return {
        "about": "PN Studio / Axis Studio broadcast datagrams (docs/pnstudio.md). Each case feeds its datagrams in "
                 "order to a fresh assembler of one sender; `results` is what each datagram gives ('frame', "
                 "'pending' or the reject reason), `frames` the frames completed in order, `rejects` the counts "
                 "by reason afterwards (an unfinished split frame counts `incomplete` when the next header "
                 "arrives). `values_hex` is the float32 little-endian bytes, exact; `values` the same as numbers "
                 "('nan', '-nan', 'inf', '-inf' as strings). Made by tests/tools/make_pns_vectors.py.",
        "split_first_size": SPLIT_FIRST,
        "max_data_count": MAX_COUNT,
        "cases": cases,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("shared", nargs="?", type=Path, default=ROOT.parent / "shared" / "data")
    p.add_argument("-o", "--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(build(a.shared), indent=1, ensure_ascii=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
