"""The LCM schema speaks the same bytes in C++ and Python: each side logs the shared vectors, the other reads them."""

from __future__ import annotations

import json
import subprocess

import lcm
import pytest

from hisc4d import msgs
from hisc4d.io.lcmlog import LcmLogReader

BYTE_FIELDS = {"data"}


def build(type_name: str, fields: dict):
    msg = getattr(msgs.hiscmsg, type_name)()
    for name, value in fields.items():
        if name in BYTE_FIELDS:
            value = bytes.fromhex(value)
            msg.nbytes = len(value)
        setattr(msg, name, value)
    return msg


def assert_fields(msg, fields: dict):
    for name, want in fields.items():
        got = getattr(msg, name)
        if name in BYTE_FIELDS:
            want = bytes.fromhex(want)
        if isinstance(got, tuple):
            got = list(got)
        assert got == want, f"{type(msg).__name__}.{name}: {got!r} != {want!r}"


@pytest.fixture(scope="module")
def vectors(common_dir):
    path = common_dir / "vectors" / "lcm" / "messages.json"
    return path, json.loads(path.read_text())["messages"]


def test_python_log_decodes_in_cpp(vectors, bin_dir, tmp_path):
    path, messages = vectors
    log_path = tmp_path / "py.lcm"
    log = lcm.EventLog(str(log_path), "w", overwrite=True)
    for i, m in enumerate(messages):
        log.write_event(1000 + i, m["channel"], build(m["type"], m["fields"]).encode())
    log.close()
    run = subprocess.run([bin_dir / "hisc-lcm-vectors", "check", path, log_path], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.count("ok ") == len(messages)


def test_cpp_log_decodes_in_python(vectors, bin_dir, tmp_path):
    path, messages = vectors
    log_path = tmp_path / "cpp.lcm"
    subprocess.run([bin_dir / "hisc-lcm-vectors", "write", path, log_path], check=True)
    events = list(LcmLogReader(log_path))
    assert len(events) == len(messages)
    for ev, m in zip(events, messages):
        assert ev.channel == m["channel"]
        cls = getattr(msgs.hiscmsg, m["type"])
        assert_fields(cls.decode(ev.data), m["fields"])


def test_live_publish_over_loopback_multicast(vectors):
    """The same messages cross a real LCM bus (udpm, ttl=0 so nothing leaves the host)."""
    _, messages = vectors
    lc = lcm.LCM("udpm://239.255.76.67:7667?ttl=0")
    received = []
    subs = [lc.subscribe(m["channel"], lambda ch, data: received.append((ch, data))) for m in messages]
    for m in messages:
        lc.publish(m["channel"], build(m["type"], m["fields"]).encode())
    while len(received) < len(messages) and lc.handle_timeout(1000) > 0:
        pass
    for s in subs:
        lc.unsubscribe(s)
    assert [ch for ch, _ in received] == [m["channel"] for m in messages]
    for (_, data), m in zip(received, messages):
        assert_fields(getattr(msgs.hiscmsg, m["type"]).decode(data), m["fields"])


def test_truncated_log_keeps_whole_events(vectors, bin_dir, tmp_path):
    path, messages = vectors
    log_path = tmp_path / "cut.lcm"
    subprocess.run([bin_dir / "hisc-lcm-vectors", "write", path, log_path], check=True)
    data = log_path.read_bytes()
    log_path.write_bytes(data[: len(data) - 10])
    reader = LcmLogReader(log_path)
    events = list(reader)
    assert len(events) == len(messages) - 1
    assert reader.damage and "after event" in reader.damage
