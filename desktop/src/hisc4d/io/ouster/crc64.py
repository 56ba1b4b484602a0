"""CRC-64/XZ (ECMA-182 reflected), the checksum at the end of firmware-3 Ouster packets.

liblzma (always present on Debian, and the library the C++ side uses) computes exactly this CRC.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_lib_name = ctypes.util.find_library("lzma") or "liblzma.so.5"
_lzma = ctypes.CDLL(_lib_name)
_lzma.lzma_crc64.restype = ctypes.c_uint64
_lzma.lzma_crc64.argtypes = (ctypes.c_char_p, ctypes.c_size_t, ctypes.c_uint64)


def crc64(data: bytes) -> int:
    return _lzma.lzma_crc64(data, len(data), 0)
