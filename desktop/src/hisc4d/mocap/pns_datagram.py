"""PN Studio / Axis Studio BVH broadcast datagrams: decode and encode, the same rules as the device's C++ decoder.

Two binary header layouts (64 bytes, tokens 0xDDFF at 0 and 0xEEFF at 62; the data version picks the layout),
frames split over several datagrams, and the string form `<avatar index> <avatar name> v0 v1 ... ||`. Layouts,
sources and every rule: docs/pnstudio.md. Bad datagrams give a `Reject` reason, never an exception.
"""

from __future__ import annotations

import re
import struct
from collections import Counter
from dataclasses import dataclass
from enum import Enum

import numpy as np

HEADER_SIZE = 64
START_TOKEN = 0xDDFF  # bytes FF DD
END_TOKEN = 0xEEFF  # at offset 62
MAX_DATA_COUNT = 4096  # floats; a 59-joint frame with everything is 360
SPLIT_FIRST_SIZE = 1472  # what fits one 1500-byte Ethernet frame
CURRENT_VERSION = (1, 1, 0, 0)  # (major, minor, revision, build)
LEGACY_VERSION = (1, 0, 0, 2)

# Current header: 0 u16 token, 2 u8 build/revision/minor/major, 6 u16 count, 8 u8 disp, 9 u8 ref, 10 u32 index,
# 14 char[32] name, 46 u32 frame index, 50 3 x u32 reserved, 62 u16 token.
_CURRENT = struct.Struct("<H4BHBBI32sI12xH")
# Older header (data version 1.0.x.x): 6 u32 count, 10 u32 disp, 14 u32 ref, 18 u32 index, 22 char[32] name,
# 54 2 x u32 reserved, 62 u16 token.
_LEGACY = struct.Struct("<H4BIIII32s8xH")
_SPACE = b" \t\n\r\x0b\x0c"
_DEC = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NAN = re.compile(rb"([+-]?)nan(?:\([A-Za-z0-9_]*\))?", re.I)
_INF = re.compile(rb"([+-]?)inf(?:inity)?", re.I)
_MSVC = re.compile(rb"([+-]?)1\.#(inf|ind|qnan|snan)[0-9]*", re.I)  # Microsoft's C library before 2015
_FLT_MAX = float(np.finfo(np.float32).max)
_TO_INF = float.fromhex("0x1.ffffffp127")  # FLT_MAX + half an ulp: rounds to infinity


class Reject(str, Enum):
    TRUNCATED = "truncated"
    OVERSIZED = "oversized"
    BAD_TOKEN = "bad_token"
    BAD_FLAGS = "bad_flags"
    BAD_COUNT = "bad_count"
    BAD_TEXT = "bad_text"
    INCOMPLETE = "incomplete"  # a split frame whose continuation never came


class Form(str, Enum):
    BINARY = "binary"  # current header: u16 count, u8 flags, frame index
    BINARY_LEGACY = "binary_legacy"  # data version 1.0.x.x: u32 count, u32 BOOL flags, no frame index
    TEXT = "text"


@dataclass(frozen=True)
class PnsHeader:
    form: Form
    version: tuple[int, int, int, int] | None  # (major, minor, revision, build); None in the text form
    data_count: int
    with_displacement: bool | None  # None: the text form does not say
    with_reference: bool | None
    avatar_index: int
    avatar_name: str  # the bytes before the first NUL (at most 32), UTF-8 with bad bytes replaced
    frame_index: int | None  # None: the form has none (older header, text)


@dataclass(frozen=True, eq=False)
class PnsPacket:
    header: PnsHeader
    values: np.ndarray  # (data_count,) float32


def is_legacy(version: tuple[int, int, int, int]) -> bool:
    return version[0] == 1 and version[1] == 0


def frame_size(h: PnsHeader) -> int:
    """Bytes a binary frame of this header takes: header + 4 * data_count."""
    return HEADER_SIZE + 4 * h.data_count


def has_header(data: bytes) -> bool:
    """The datagram begins with a whole binary header (both tokens): a new frame, not a continuation."""
    return len(data) >= HEADER_SIZE and data[:2] == b"\xff\xdd" and data[62:64] == b"\xff\xee"


def _name(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("utf-8", "replace")


def _flag(v: int) -> bool | None:
    return None if v > 1 else v == 1


def _binary_header(data: bytes) -> PnsHeader | Reject:
    if len(data) < HEADER_SIZE:
        return Reject.TRUNCATED
    if data[62:64] != b"\xff\xee":
        return Reject.BAD_TOKEN
    version = (data[5], data[4], data[3], data[2])
    if is_legacy(version):
        _, _, _, _, _, count, disp, ref, index, name, _ = _LEGACY.unpack_from(data)
        form, frame_index = Form.BINARY_LEGACY, None
    else:
        _, _, _, _, _, count, disp, ref, index, name, frame_index, _ = _CURRENT.unpack_from(data)
        form = Form.BINARY
    disp, ref = _flag(disp), _flag(ref)
    if disp is None or ref is None:
        return Reject.BAD_FLAGS
    if count == 0 or count > MAX_DATA_COUNT:
        return Reject.BAD_COUNT
    return PnsHeader(form, version, count, disp, ref, index, _name(name), frame_index)


def looks_like_text(data: bytes) -> bool:
    """After any leading ASCII whitespace the datagram begins with a digit (the avatar index)."""
    s = data.lstrip(_SPACE)
    return bool(s) and 0x30 <= s[0] <= 0x39


def _float32(d: float) -> np.float32:
    a = abs(d)
    if a >= _TO_INF:
        return np.float32(np.copysign(np.inf, d))
    if a > _FLT_MAX:
        return np.float32(np.copysign(_FLT_MAX, d))
    return np.float32(d)


def _nan(negative: bool) -> np.float32:
    return np.uint32(0xFFC00000 if negative else 0x7FC00000).view(np.float32)


def parse_number(token: bytes) -> np.float32 | None:
    """One number of the text grammar as float32 (decimal -> nearest double -> nearest float32), or None."""
    if _DEC.fullmatch(token):
        return _float32(float(token))
    m = _NAN.fullmatch(token)
    if m:
        return _nan(m.group(1) == b"-")
    m = _INF.fullmatch(token)
    if m:
        return np.float32(-np.inf if m.group(1) == b"-" else np.inf)
    m = _MSVC.fullmatch(token)
    if m:
        negative = m.group(1) == b"-"
        return np.float32(-np.inf if negative else np.inf) if m.group(2).lower() == b"inf" else _nan(negative)
    return None


def decode_text(data: bytes) -> PnsPacket | Reject:
    """One text record; the header has form text, no flags, no frame index."""
    data = bytes(data)
    end = data.find(b"||")
    if end < 0 or data[end + 2:].strip(_SPACE):
        return Reject.BAD_TEXT
    tokens = data[:end].split()
    if len(tokens) < 2:
        return Reject.BAD_TEXT
    index, name = tokens[0], tokens[1]
    if len(index) > 10 or not index.isdigit() or int(index) > 0xFFFFFFFF:
        return Reject.BAD_TEXT
    if len(name) > 32 or b"\0" in name:
        return Reject.BAD_TEXT
    count = len(tokens) - 2
    if count == 0 or count > MAX_DATA_COUNT:
        return Reject.BAD_COUNT
    values = np.empty(count, np.float32)
    for i, t in enumerate(tokens[2:]):
        v = parse_number(t)
        if v is None:
            return Reject.BAD_TEXT
        values[i] = v
    h = PnsHeader(Form.TEXT, None, count, None, None, int(index), name.decode("utf-8", "replace"), None)
    return PnsPacket(h, values)


def read_header(data: bytes) -> PnsHeader | Reject:
    """The header of a binary datagram (a whole frame or the first part of a split one) or of a text datagram."""
    data = bytes(data)
    if len(data) < 2:
        return Reject.TRUNCATED
    if data[:2] == b"\xff\xdd":
        return _binary_header(data)
    if looks_like_text(data):
        p = decode_text(data)
        return p if isinstance(p, Reject) else p.header
    return Reject.BAD_TOKEN


def _values(h: PnsHeader, data: bytes) -> np.ndarray:
    return np.frombuffer(data, "<f4", h.data_count, HEADER_SIZE).astype(np.float32)


def decode_datagram(data: bytes) -> PnsPacket | Reject:
    """A datagram that holds one whole frame: binary (exactly header + 4 * count bytes) or text."""
    data = bytes(data)
    if len(data) < 2:
        return Reject.TRUNCATED
    if data[:2] != b"\xff\xdd":
        return decode_text(data) if looks_like_text(data) else Reject.BAD_TOKEN
    h = _binary_header(data)
    if isinstance(h, Reject):
        return h
    if len(data) != frame_size(h):
        return Reject.TRUNCATED if len(data) < frame_size(h) else Reject.OVERSIZED
    return PnsPacket(h, _values(h, data))


class PnsAssembler:
    """Frames of one sender (address:port) out of its datagrams, joining frames split over several: a datagram that
    begins with a whole header opens a frame of 64 + 4 * data_count bytes; while one is open, any other datagram is
    its continuation. `add` gives the frame, None while one is pending, or the reject reason (counted)."""

    def __init__(self):
        self._open = bytearray()
        self._open_header: PnsHeader | None = None
        self.rejects: Counter[Reject] = Counter()
        self.frames = 0

    @property
    def pending(self) -> bool:
        return bool(self._open)

    def flush(self) -> None:
        """Gives up an open frame (counted incomplete)."""
        if self._open:
            self._open.clear()
            self.rejects[Reject.INCOMPLETE] += 1

    def _reject(self, r: Reject) -> Reject:
        self.rejects[r] += 1
        return r

    def _frame(self, p: PnsPacket) -> PnsPacket:
        self.frames += 1
        return p

    def add(self, data: bytes) -> PnsPacket | Reject | None:
        data = bytes(data)
        if self._open and not has_header(data):
            want = frame_size(self._open_header)
            if len(self._open) + len(data) > want:
                self._open.clear()
                return self._reject(Reject.OVERSIZED)
            self._open += data
            if len(self._open) < want:
                return None
            whole, self._open = bytes(self._open), bytearray()
            return self._frame(PnsPacket(self._open_header, _values(self._open_header, whole)))
        self.flush()  # a new header ends an unfinished frame
        if data[:2] == b"\xff\xdd":
            h = read_header(data)
            if isinstance(h, Reject):
                return self._reject(h)
            want = frame_size(h)
            if len(data) > want:
                return self._reject(Reject.OVERSIZED)
            if len(data) == want:
                return self._frame(PnsPacket(h, _values(h, data)))
            self._open, self._open_header = bytearray(data), h
            return None
        p = decode_datagram(data)
        return self._reject(p) if isinstance(p, Reject) else self._frame(p)


def _check_values(values, what: str) -> np.ndarray:
    v = np.ascontiguousarray(values, dtype="<f4").ravel()
    if not 1 <= v.size <= MAX_DATA_COUNT:
        raise ValueError(f"{what}: {v.size} values, not 1 to {MAX_DATA_COUNT}")
    return v


def encode_binary(values, avatar_index: int, avatar_name: str, frame_index: int | None = 0, *,
                  with_displacement: bool = True, with_reference: bool = False,
                  version: tuple[int, int, int, int] = CURRENT_VERSION) -> bytes:
    """One whole binary frame as Axis Studio sends it; a 1.0.x.x version writes the older layout (no frame index).
    Reserved fields are 0. ValueError for what the layout cannot carry."""
    what = f"PN binary frame of {avatar_name!r}"
    v = _check_values(values, what)
    name = avatar_name.encode()
    if len(name) > 32:
        raise ValueError(f"{what}: the name has more than 32 bytes")
    major, minor, revision, build = version
    if is_legacy(version):
        head = _LEGACY.pack(START_TOKEN, build, revision, minor, major, v.size, int(with_displacement),
                            int(with_reference), avatar_index, name, END_TOKEN)
    else:
        if frame_index is None or not 0 <= frame_index <= 0xFFFFFFFF:
            raise ValueError(f"{what}: frame index {frame_index} does not fit the header's u32")
        head = _CURRENT.pack(START_TOKEN, build, revision, minor, major, v.size, int(with_displacement),
                             int(with_reference), avatar_index, name, frame_index, END_TOKEN)
    return head + v.tobytes()


def _text_number(x: np.float32) -> str:
    if np.isnan(x):
        return "-nan" if np.signbit(x) else "nan"
    if np.isinf(x):
        return "-inf" if x < 0 else "inf"
    return f"{float(x):.6f}"


def encode_text(values, avatar_index: int, avatar_name: str) -> bytes:
    """The text record Axis Studio sends: values with 6 decimals, separated by one space, then ' ||'."""
    what = f"PN text record of {avatar_name!r}"
    v = _check_values(values, what)
    name = avatar_name.encode()
    if not 1 <= len(name) <= 32:
        raise ValueError(f"{what}: the name must have 1 to 32 bytes")
    if any(c in _SPACE or c == 0 for c in name):
        raise ValueError(f"{what}: the name must not hold whitespace or NUL")
    if b"||" in name:
        raise ValueError(f"{what}: the name must not hold ||")
    return (f"{avatar_index} {avatar_name} " + " ".join(_text_number(x) for x in v) + " ||").encode()


def encode(packet: PnsPacket) -> bytes:
    """A decoded packet encoded again in its own form (binary: whole, unsplit)."""
    h = packet.header
    if h.form == Form.TEXT:
        return encode_text(packet.values, h.avatar_index, h.avatar_name)
    return encode_binary(packet.values, h.avatar_index, h.avatar_name, h.frame_index,
                         with_displacement=bool(h.with_displacement), with_reference=bool(h.with_reference),
                         version=h.version)


def split_datagram(data: bytes, first_size: int = SPLIT_FIRST_SIZE) -> list[bytes]:
    """A datagram cut as a host that splits frames sends it: the first `first_size` bytes (header and the first
    floats), then continuations of at most first_size bytes. One piece when it fits."""
    if first_size < HEADER_SIZE:
        raise ValueError(f"PN datagram split: the first part must hold the 64-byte header, not {first_size}")
    return [data[i:i + first_size] for i in range(0, len(data), first_size)] or [b""]
