"""PN Studio / Axis Studio datagrams: every shared vector decodes to its expected values, the encoders reproduce the
vectors' bytes, the skeleton view reads the real Axis frame, and no input makes the decoder raise."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from hisc4d.mocap import pns_datagram as pns
from hisc4d.mocap.pns_datagram import PnsAssembler, PnsPacket, Reject
from hisc4d.mocap.pns_frame import PnsSkeleton


@pytest.fixture(scope="module")
def vectors(common_dir):
    return json.loads((common_dir / "vectors" / "pnstudio" / "datagrams.json").read_text())


@pytest.fixture(scope="module")
def cases(vectors):
    return {c["name"]: c for c in vectors["cases"]}


def result_name(r) -> str:
    if r is None:
        return "pending"
    return r.value if isinstance(r, Reject) else "frame"


def frame_dict(p: PnsPacket) -> dict:
    h = p.header
    return {"form": h.form.value, "version": list(h.version) if h.version else None, "data_count": h.data_count,
            "with_displacement": h.with_displacement, "with_reference": h.with_reference,
            "avatar_index": h.avatar_index, "avatar_name": h.avatar_name, "frame_index": h.frame_index,
            "values_hex": p.values.astype("<f4").tobytes().hex()}


def run_case(case) -> tuple[list[str], list[PnsPacket], PnsAssembler]:
    a = PnsAssembler()
    results, frames = [], []
    for d in case["datagrams"]:
        r = a.add(bytes.fromhex(d))
        results.append(result_name(r))
        if isinstance(r, PnsPacket):
            frames.append(r)
    return results, frames, a


def test_constants_match_the_vectors(vectors):
    assert vectors["max_data_count"] == pns.MAX_DATA_COUNT
    assert vectors["split_first_size"] == pns.SPLIT_FIRST_SIZE
    assert len(vectors["cases"]) >= 40


def test_every_case_decodes_as_expected(vectors):
    for case in vectors["cases"]:
        results, frames, a = run_case(case)
        assert results == case["results"], case["name"]
        want = [{k: v for k, v in f.items() if k != "values"} for f in case["frames"]]
        assert [frame_dict(p) for p in frames] == want, case["name"]
        assert {r.value: n for r, n in a.rejects.items() if n} == case["rejects"], case["name"]
        assert a.frames == len(frames)
        for p, f in zip(frames, case["frames"]):
            assert p.values.dtype == np.float32 and p.values.shape == (f["data_count"],)
            finite = [x for x in f["values"] if not isinstance(x, str)]
            assert np.array_equal(p.values[np.isfinite(p.values)].astype(np.float64), finite), case["name"]


def test_one_datagram_parse_agrees_with_the_assembler(vectors, cases):
    for case in vectors["cases"]:
        if len(case["datagrams"]) != 1:
            continue
        r = pns.decode_datagram(bytes.fromhex(case["datagrams"][0]))
        assert result_name(r) == case["results"][0], case["name"]
    first, second = (bytes.fromhex(d) for d in cases["real_frame0_split"]["datagrams"])
    assert pns.decode_datagram(first) is Reject.TRUNCATED
    h = pns.read_header(first)
    assert (h.avatar_index, h.avatar_name, h.frame_index, h.data_count) == (0, "Avatar00", 0, 354)
    assert pns.read_header(second) is Reject.BAD_TOKEN  # a continuation


def test_binary_frames_encode_to_the_vector_bytes(vectors):
    checked = 0
    for case in vectors["cases"]:
        if not case["frames"] or case["rejects"] or case["name"] == "utf8_name_junk_after_nul":
            continue
        if case["frames"][0]["form"] == "text":
            continue
        _, frames, _ = run_case(case)
        assert b"".join(pns.encode(p) for p in frames) == b"".join(bytes.fromhex(d) for d in case["datagrams"])
        checked += 1
    assert checked >= 12


def test_split_reproduces_the_vector_datagrams(cases):
    for name, first in [("real_frame0_split", 1472), ("two_performers_split", 1472),
                        ("legacy_no_disp_reference_split", 100)]:
        _, frames, _ = run_case(cases[name])
        parts = [part for p in frames for part in pns.split_datagram(pns.encode(p), first)]
        assert [p.hex() for p in parts] == cases[name]["datagrams"], name


def test_text_form_of_the_real_frame(cases):
    want = bytes.fromhex(cases["text_real_frame0"]["datagrams"][0])
    _, (text,), _ = run_case(cases["text_real_frame0"])
    assert pns.encode(text) == want
    _, (binary,), _ = run_case(cases["real_frame0_disp"])
    assert pns.encode_text(binary.values, 0, "Avatar00") == want  # the file's own 6-decimal tokens again
    assert np.array_equal(text.values, binary.values)


def test_text_spells_non_finite_values():
    v = np.array([np.nan, -np.nan, np.inf, -np.inf, -0.0, 1e-7, 3.4028235e38], np.float32)
    v[1] = np.uint32(0xFFC00000).view(np.float32)
    s = pns.encode_text(v, 2, "B")
    assert s == b"2 B nan -nan inf -inf -0.000000 0.000000 340282346638528859811704183484516925440.000000 ||"
    p = pns.decode_text(s)
    assert p.values[:2].view(np.uint32).tolist() == [0x7FC00000, 0xFFC00000]
    assert p.values[6] == np.float32(3.4028235e38)


@pytest.mark.parametrize("token, bits", [
    (b"+1.5", 0x3FC00000), (b".5", 0x3F000000), (b"5.", 0x40A00000), (b"-0", 0x80000000),
    (b"1e39", 0x7F800000), (b"3.4028235e38", 0x7F7FFFFF), (b"3.4028236e38", 0x7F800000), (b"1e-50", 0),
    (b"NaN(ind)", 0x7FC00000), (b"-1.#IND00", 0xFFC00000), (b"1.#INF00", 0x7F800000), (b"-Infinity", 0xFF800000),
])
def test_number_grammar(token, bits):
    assert np.float32(pns.parse_number(token)).view(np.uint32) == bits


@pytest.mark.parametrize("token", [b"", b"-", b".", b"e5", b"1e", b"1.2.3", b"0x10", b"1_000", b"--1", b"nan(",
                                   b"infinit", b"1.#INFINITY", b"1,5", "١".encode()])
def test_number_grammar_refuses(token):
    assert pns.parse_number(token) is None


def test_encoders_refuse_what_the_forms_cannot_carry():
    with pytest.raises(ValueError, match="0 values"):
        pns.encode_binary([], 0, "A")
    with pytest.raises(ValueError, match="more than 32 bytes"):
        pns.encode_binary([1.0], 0, "N" * 33)
    with pytest.raises(ValueError, match="frame index -1"):
        pns.encode_binary([1.0], 0, "A", -1)
    assert len(pns.encode_binary([1.0], 0, "A", None, version=pns.LEGACY_VERSION)) == 68
    with pytest.raises(ValueError, match="whitespace"):
        pns.encode_text([1.0], 0, "two words")
    with pytest.raises(ValueError, match=r"\|\|"):
        pns.encode_text([1.0], 0, "a||b")
    with pytest.raises(ValueError, match="1 to 32 bytes"):
        pns.encode_text([1.0], 0, "")
    with pytest.raises(ValueError, match="64-byte header"):
        pns.split_datagram(bytes(100), 63)


def test_skeleton_view_of_the_real_frame(cases):
    _, (disp,), _ = run_case(cases["real_frame0_disp"])
    _, (nod,), _ = run_case(cases["real_frame0_no_disp"])
    _, (ref,), _ = run_case(cases["real_frame0_no_disp_reference"])
    s = PnsSkeleton(59, True, False)
    assert s.fits(disp) and not PnsSkeleton(59, False, False).fits(disp) and not PnsSkeleton(58).fits(disp)
    root, rot, reference = s.split(disp.values)
    assert root.tolist() == np.float32([-8.964398, 108.673515, 16.348038]).tolist() and reference is None
    assert rot.shape == (59, 3) and rot[1].tolist() == np.float32([4.830763, 0.898616, -0.442021]).tolist()
    assert abs(root[1] / 100 - 1.08673515) < 1e-7  # hips height, m
    root2, rot2, _ = PnsSkeleton(59, False, False).split(nod.values)
    assert np.array_equal(root2, root) and np.array_equal(rot2, rot)
    sr = PnsSkeleton(59, False, True)
    assert sr.fits(ref) and sr.value_count == 186
    root3, rot3, reference = sr.split(ref.values)
    assert np.array_equal(root3, root) and np.array_equal(rot3, rot) and reference[0] == 12.5
    many = np.stack([disp.values, disp.values])
    assert s.split(many)[1].shape == (2, 59, 3)
    assert s.hips_height_m(disp.values) == pytest.approx(1.08673515, abs=1e-7)
    assert sr.hips_height_m(ref.values) == pytest.approx(1.08673515, abs=1e-7)  # the reference turns about Y
    assert s.hips_height_m(many).shape == (2,)


def test_hips_height_through_the_reference():
    s = PnsSkeleton(1, True, True)
    v = np.float32([0, 10, 0, 0, 90, 0, 3, 100, 20, 0, 0, 0])
    assert s.hips_height_m(v) == pytest.approx(-0.1, abs=1e-12)  # Rx(90) takes z to y
    v[3:5] = [90, 0]
    assert s.hips_height_m(v) == pytest.approx(1.10, abs=1e-12)
    assert PnsSkeleton(1, True, True, "XYZ").hips_height_m(v) == pytest.approx(-0.1, abs=1e-12)


def test_damaged_datagrams_are_counted_never_raised(vectors):
    rng = random.Random(7)
    a = PnsAssembler()
    for case in vectors["cases"]:
        for h in case["datagrams"]:
            d = bytes.fromhex(h)
            for _ in range(20):
                m = bytearray(d)
                op = rng.randrange(3)
                if op == 0 and m:
                    m[rng.randrange(len(m))] ^= 1 << rng.randrange(8)
                elif op == 1:
                    del m[rng.randrange(len(m) + 1):]
                else:
                    m.append(rng.randrange(256))
                pns.decode_datagram(bytes(m))
                pns.read_header(bytes(m))
                r = a.add(bytes(m))
                assert r is None or isinstance(r, (Reject, PnsPacket))
    assert sum(a.rejects.values()) > 0 and a.frames > 0
