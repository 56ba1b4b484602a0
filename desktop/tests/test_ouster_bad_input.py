"""Bad packets are counted by reason and never stop the decoder; a damaged file keeps what came before."""

from __future__ import annotations

import numpy as np
import pytest

from hisc4d.errors import HiscError
from hisc4d.io.ouster.metadata import load_metadata
from hisc4d.io.ouster.source import decode
from hisc4d.io.pcap import PcapReader, PcapWriter
from hisc4d.paths import shared_data_dir

PCAPS = shared_data_dir() / "ouster" / "pcaps"


def _datagrams(name):
    with PcapReader(PCAPS / name) as r:
        return [(d.time_ns, d.src_port, d.dst_port, d.payload) for d in r]


def _write(path, datagrams, mtu=None):
    with PcapWriter(path, mtu=mtu) as w:
        for d in datagrams:
            w.write(*d)
    return path


@pytest.fixture(scope="module")
def crc_capture():
    return _datagrams("crc_test.pcap"), load_metadata(PCAPS / "crc_test.json")


def _edit(datagrams, index, payload):
    out = list(datagrams)
    t, sp, dp, _ = out[index]
    out[index] = (t, sp, dp, payload)
    return out


def _first_lidar(datagrams):
    return next(i for i, d in enumerate(datagrams) if len(d[3]) == 8448)


@pytest.mark.parametrize(
    "damage, reason",
    [
        (lambda p: p[:1000], "lidar.truncated"),
        (lambda p: p + b"\x00" * 16, "lidar.oversized"),
        (lambda p: p[:2] + bytes([p[2] ^ 0xFF]) + p[3:4] + bytes([p[4] ^ 0x01]) + p[5:], "lidar.wrong_init_id"),
        (lambda p: p[:100] + bytes([p[100] ^ 0x40]) + p[101:], "lidar.bad_crc"),
        (lambda p: b"\x02\x00" + p[2:], "lidar.wrong_packet_type"),
        (lambda p: p[:7] + bytes([p[7] ^ 0x10]) + p[8:], "lidar.wrong_serial"),
    ],
)
def test_bad_lidar_packet_is_counted_and_skipped(crc_capture, tmp_path, damage, reason):
    datagrams, info = crc_capture
    i = _first_lidar(datagrams)
    path = _write(tmp_path / "bad.pcap", _edit(datagrams, i, damage(datagrams[i][3])))
    result = decode(path, info)
    assert result.stats.rejected == {reason: 1}
    assert [f.frame_id for f in result.frames] == [254, 255]
    assert result.frames[0].valid_columns == 512 - 16  # the one bad packet's columns are missing
    assert not result.frames[0].complete


def test_garbage_datagrams_on_the_lidar_port_are_counted(crc_capture, tmp_path):
    datagrams, info = crc_capture
    rng = np.random.default_rng(7)
    junk = [(datagrams[0][0], 7502, 7502, rng.bytes(int(n))) for n in rng.integers(0, 9000, 50)]
    junk += [(datagrams[0][0], 7502, 7503, rng.bytes(47))]
    result = decode(_write(tmp_path / "junk.pcap", junk + datagrams), info)
    assert sum(result.stats.rejected.values()) == 51
    assert [f.frame_id for f in result.frames] == [254, 255]
    assert result.frames[0].complete


def test_wrong_profile_metadata_rejects_every_packet(tmp_path):
    # lb_n3 packets (low bandwidth, 8448 B) read with the single-return metadata of another sensor
    result = decode(PCAPS / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap", PCAPS / "OS-2-128-U1_v2.3.0_1024x10.json")
    assert result.frames == []
    assert result.stats.rejected["lidar.truncated"] == 192


def test_truncated_file_keeps_the_frames_before_the_damage(tmp_path):
    data = (PCAPS / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap").read_bytes()
    cut = tmp_path / "cut.pcap"
    cut.write_bytes(data[: int(len(data) * 0.8)])
    result = decode(cut, PCAPS / "OS-1-128_v2.3.0_1024x10.json")
    assert result.stats.damage and "cut.pcap" in result.stats.damage
    assert [f.frame_id for f in result.frames][:2] == [1795, 1796]
    assert result.frames[0].complete and result.frames[1].complete


def test_not_a_pcap_is_one_clear_line(tmp_path):
    bad = tmp_path / "notes.pcap"
    bad.write_text("hello")
    with pytest.raises(HiscError, match="notes.pcap: not a pcap or pcapng file"):
        decode(bad, PCAPS / "crc_test.json")


def test_fragmented_capture_decodes_like_the_whole_one(tmp_path):
    datagrams = _datagrams("OS-1-128_v2.3.0_1024x10_lb_n3.pcap")
    meta = PCAPS / "OS-1-128_v2.3.0_1024x10.json"
    whole = decode(PCAPS / "OS-1-128_v2.3.0_1024x10_lb_n3.pcap", meta)
    with PcapReader(_write(tmp_path / "frag.pcap", datagrams, mtu=1500)) as r:
        assert len(list(r)) == len(datagrams)
        assert r.stats.fragments.reassembled == 192  # every lidar datagram, no IMU one (48 B fits)
    frag = decode(tmp_path / "frag.pcap", meta)
    assert [f.frame_id for f in frag.frames] == [f.frame_id for f in whole.frames]
    for a, b in zip(frag.frames, whole.frames):
        assert np.array_equal(a.range, b.range) and np.array_equal(a.timestamp, b.timestamp)


def test_tcpdump_fragments_in_the_real_recordings():
    with PcapReader(PCAPS / "same_ports_legacy.pcap") as r:
        sizes = sorted(len(d.payload) for d in r)
    assert sizes == [12608, 24896]
    with PcapReader(PCAPS / "duplicate_id.pcap") as r:
        got = list(r)
        assert [len(d.payload) for d in got] == [8448]
        assert r.stats.fragments.expired == 1  # a stale first fragment 88 s before the real datagram


def test_pcapng_decodes_like_pcap(tmp_path):
    import dpkt

    path = tmp_path / "capture.pcapng"
    with open(path, "wb") as fh, open(PCAPS / "crc_test.pcap", "rb") as src:
        w = dpkt.pcapng.Writer(fh)
        for ts, buf in dpkt.pcap.Reader(src):
            w.writepkt(buf, ts)
    a = decode(path, PCAPS / "crc_test.json")
    b = decode(PCAPS / "crc_test.pcap", PCAPS / "crc_test.json")
    assert [f.frame_id for f in a.frames] == [f.frame_id for f in b.frames]
    assert all(np.array_equal(x.range, y.range) for x, y in zip(a.frames, b.frames))
    assert np.array_equal(a.imu.ts, b.imu.ts)


def test_stale_fragment_with_a_reused_ip_id_is_given_up():
    from hisc4d.io.pcap import Ipv4Reassembler

    r = Ipv4Reassembler()
    old, new = bytes(range(200)) * 15, bytes(reversed(range(200))) * 15
    assert r.add("k", 0, old[:1480], True, time_ns=0) is None
    assert r.add("k", 1480, new[1480:], False, time_ns=5_000_000_000) is None  # the same id 5 s later
    assert r.add("k", 0, new[:1480], True, time_ns=5_000_000_100) == new
    assert r.stats.expired == 1
