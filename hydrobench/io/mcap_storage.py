"""The MCAP storage under the bench's bag writer: rosbags' layout, chunked and indexed fast.

rosbags' ``McapWriter`` writes the file header, schemas, channels and the summary; this
subclass changes how messages reach a chunk and how a chunk is closed, and writes the very
same bytes (https://mcap.dev/spec):

* Messages arrive as complete MCAP message records, one (``append``) or a block of many
  (``append_block``, records laid end to end in a numpy byte array). A chunk is closed
  after the first message that takes it to ``chunk_size`` bytes or more, in both cases.
* The message index of the open chunk is kept as arrays (channel, log time, offset)
  instead of a list of tuples per channel, and written with numpy when the chunk closes:
  per channel in the order the channels first appear in the chunk, each channel's
  entries in write order, as rosbags does.
* Every finished chunk is flushed to the OS at once, so a writer killed with SIGKILL loses
  at most the chunk it was filling.
"""

from __future__ import annotations

import struct
from array import array
from collections import defaultdict
from io import BytesIO
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

from hydrobench.io.mcap_records import OP_CHUNK, OP_MESSAGE, OP_MESSAGE_INDEX

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2.enums import CompressionMode

MSG_HEAD = struct.Struct('<BQHIQQ')
"""MCAP message record head: opcode, record length, channel id, sequence, log and publish
time (ns)."""
MSG_OVERHEAD = MSG_HEAD.size - 9
"""Bytes of a message record's body before the message data."""

_NO_START = 2**63 - 1
_RECORD_HEAD = struct.Struct('<BQ')
_CHUNK_HEAD = struct.Struct('<QQQI')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_INDEX_HEAD = struct.Struct('<HI')
_INDEX_ENTRY = np.dtype([('t', '<u8'), ('offset', '<u8')])


def _string(text: str) -> bytes:
    raw = text.encode()
    return _U32.pack(len(raw)) + raw


def _record(op: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(op, len(body)) + body


class _ChunkIndex:
    """Channel id, log time and offset of each message of the open chunk, in write order."""

    def __init__(self) -> None:
        self.cids = array('H')
        self.stamps = array('q')
        self.offsets = array('q')
        self.blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.count = 0

    def add(self, cid: int, stamp: int, offset: int) -> None:
        """One message."""
        self.cids.append(cid)
        self.stamps.append(stamp)
        self.offsets.append(offset)
        self.count += 1

    def add_block(self, cids: np.ndarray, stamps: np.ndarray, offsets: np.ndarray) -> None:
        """Many messages (arrays of equal length), after those added so far."""
        self._seal()
        self.blocks.append((cids, stamps, offsets))
        self.count += len(cids)

    def _seal(self) -> None:
        if self.cids:
            self.blocks.append((np.frombuffer(self.cids, dtype=np.uint16),
                                np.frombuffer(self.stamps, dtype=np.int64),
                                np.frombuffer(self.offsets, dtype=np.int64)))
            self.cids, self.stamps, self.offsets = array('H'), array('q'), array('q')

    def records(self, first_offset: int) -> tuple[bytes, list[tuple[int, int]]]:
        """The chunk's message index records, and (channel, file offset) of each.

        ``first_offset`` is the file offset at which the first of them will be written.
        """
        self._seal()
        if not self.blocks:
            return b'', []
        cids = np.concatenate([b[0] for b in self.blocks])
        stamps = np.concatenate([b[1] for b in self.blocks])
        offsets = np.concatenate([b[2] for b in self.blocks])
        present, first = np.unique(cids, return_index=True)
        parts: list[bytes] = []
        where: list[tuple[int, int]] = []
        pos = first_offset
        for cid in present[np.argsort(first)].tolist():
            mine = cids == cid
            entries = np.empty(int(mine.sum()), dtype=_INDEX_ENTRY)
            entries['t'] = stamps[mine]
            entries['offset'] = offsets[mine]
            body = _INDEX_HEAD.pack(cid, entries.nbytes) + entries.tobytes()
            where.append((cid, pos))
            rec = _record(OP_MESSAGE_INDEX, body)
            parts.append(rec)
            pos += len(rec)
        return b''.join(parts), where


class McapStorage(McapWriter):
    """rosbags' MCAP storage with a chosen chunk size, block appends and a flush per chunk."""

    def __init__(self, path: Path, compression: CompressionMode, *, chunk_size: int) -> None:
        super().__init__(path, compression)
        self.chunk_size = chunk_size
        self.index = _ChunkIndex()
        self.bio.flush()

    @property
    def has_messages(self) -> bool:
        """Whether the open chunk holds messages."""
        return self.index.count > 0

    def append(self, cid: int, timestamp: int, record: bytes) -> None:
        """Add one complete MCAP message record to the open chunk (timestamp in ns)."""
        chunk = self.chunk
        bio = chunk.bio
        self.index.add(cid, timestamp, bio.tell())
        bio.write(record)
        self.channel_stats[cid] += 1
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        if bio.tell() >= self.chunk_size:
            self.close_chunk()

    def append_block(self, data: np.ndarray, ends: np.ndarray, cids: np.ndarray,
                     stamps: np.ndarray) -> None:
        """Add message records laid end to end: ``data`` (uint8), the end offset of each
        record in it (increasing), its channel id and its log time (ns)."""
        n = len(ends)
        starts = np.empty(n, dtype=np.int64)
        starts[0:1] = 0
        starts[1:] = ends[:-1]
        i = 0
        while i < n:
            chunk = self.chunk
            used = chunk.bio.tell()
            base = int(starts[i])
            j = int(np.searchsorted(ends, base + self.chunk_size - used, side='left'))
            last = min(j, n - 1)
            stop = int(ends[last])
            chunk.bio.write(memoryview(data[base:stop]))
            mine = slice(i, last + 1)
            self.index.add_block(cids[mine], stamps[mine], starts[mine] + (used - base))
            t = stamps[mine]
            chunk.message_start_time = min(chunk.message_start_time, int(t.min()))
            chunk.message_end_time = max(chunk.message_end_time, int(t.max()))
            counts = np.bincount(cids[mine])
            for cid in np.flatnonzero(counts).tolist():
                self.channel_stats[cid] += int(counts[cid])
            if j < n:
                self.close_chunk()
            i = last + 1

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write serialised message ``data`` (rosbags' storage interface)."""
        head = MSG_HEAD.pack(
            OP_MESSAGE, MSG_OVERHEAD + len(data), connection.id, 0, timestamp, timestamp
        )
        self.append(connection.id, timestamp, head + bytes(data))

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes, then hand them to the OS.

        The bytes are those of rosbags' ``McapWriter.close_chunk`` (chunk record without
        CRC, message indexes, the chunk index entry kept for the summary).
        """
        chunk = self.chunk
        if self.has_messages:
            self.message_start_time = min(self.message_start_time, chunk.message_start_time)
            self.message_end_time = max(self.message_end_time, chunk.message_end_time)
        content = chunk.bio.getbuffer()
        size = len(content)
        compressed = self.compressor(bytes(content)) if self.compression else content
        stored = len(compressed)
        times = (chunk.message_start_time, chunk.message_end_time)
        head = _CHUNK_HEAD.pack(*times, size, 0) + _string(self.compression) + _U64.pack(stored)
        chunk_start = self.bio.tell()
        self.bio.write(_RECORD_HEAD.pack(OP_CHUNK, len(head) + stored))
        self.bio.write(head)
        self.bio.write(compressed)
        del content, compressed
        chunk_end = self.bio.tell()
        indexes, where = self.index.records(chunk_end)
        self.bio.write(indexes)
        entry = BytesIO()
        entry.write(struct.pack('<QQQQI', *times, chunk_start, chunk_end - chunk_start,
                                len(where) * 10))
        for cid, offset in where:
            entry.write(struct.pack('<HQ', cid, offset))
        entry.write(_U64.pack(len(indexes)) + _string(self.compression)
                    + struct.pack('<QQ', stored, size))
        self.chunks.append(entry)
        self.chunk = PendingChunk(_NO_START, 0, BytesIO(), defaultdict(list))
        self.index = _ChunkIndex()
        self.bio.flush()

    def flush(self) -> None:
        """Close the open chunk early if it holds messages; flush the file buffer."""
        if self.has_messages:
            self.close_chunk()
        else:
            self.bio.flush()
