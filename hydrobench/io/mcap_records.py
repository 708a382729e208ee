"""MCAP record layout shared by the bag writer, the recovery and the chunk scanner.

Only the pieces of the MCAP specification (https://mcap.dev/spec) that the bench reads by
hand: opcodes, the magic, length-prefixed strings, chunk bodies and the footer test.
Needs nothing but the standard library until a compressed chunk is opened.
"""

from __future__ import annotations

import os
import struct
import sys
import zlib
from pathlib import Path

MCAP_MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX = 7
OP_DATA_END = 15
_FOOTER_SIZE = 37
"""Footer record (9 + 20 bytes) plus the closing magic (8)."""


class TruncatedError(Exception):
    """A record runs past the end of its buffer (or a chunk does not check out)."""


class CompressionError(ValueError):
    """A chunk compressed with a scheme the bench does not read."""


def str_at(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    """The MCAP string (uint32 length, UTF-8) at ``pos`` and the position after it."""
    if pos + 4 > len(buf):
        raise TruncatedError
    (n,) = struct.unpack_from('<I', buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise TruncatedError
    return bytes(buf[pos + 4:end]).decode('utf-8', errors='replace'), end


def decompress(compression: str, data: bytes | memoryview) -> bytes | memoryview:
    """The records of a chunk: ``data`` as stored, decompressed ('', 'zstd' or 'lz4')."""
    if compression == '':
        return data
    if compression == 'zstd':
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        return zstd.decompress(data)
    if compression == 'lz4':
        from lz4.frame import decompress as lz4_decompress

        return lz4_decompress(bytes(data))
    raise CompressionError(f'unsupported MCAP chunk compression {compression!r}')


def chunk_records(body: bytes | memoryview) -> bytes | memoryview:
    """The uncompressed records of a chunk record's body, size- and CRC-checked.

    TruncatedError when the body is cut short, does not decompress or fails its checks;
    CompressionError for an unknown compression.
    """
    if len(body) < 32:
        raise TruncatedError
    _, _, usize, crc = struct.unpack_from('<QQQI', body, 0)
    compression, pos = str_at(body, 28)
    if pos + 8 > len(body):
        raise TruncatedError
    (csize,) = struct.unpack_from('<Q', body, pos)
    data = body[pos + 8:pos + 8 + csize]
    if len(data) != csize:
        raise TruncatedError
    try:
        records = decompress(compression, data)
    except CompressionError:
        raise
    except Exception as err:  # noqa: BLE001 - corrupt compressed data: stop here
        raise TruncatedError from err
    if len(records) != usize or (crc and zlib.crc32(records) != crc):
        raise TruncatedError
    return records


def has_footer(path: Path) -> bool:
    """Whether the MCAP file ``path`` ends with a footer and the closing magic."""
    with path.open('rb') as fobj:
        size = fobj.seek(0, os.SEEK_END)
        if size < len(MCAP_MAGIC) + _FOOTER_SIZE:
            return False
        fobj.seek(size - _FOOTER_SIZE)
        tail = fobj.read(_FOOTER_SIZE)
    return tail[:1] == bytes([OP_FOOTER]) and tail[-8:] == MCAP_MAGIC
