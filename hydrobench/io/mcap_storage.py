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
from collections.abc import Sequence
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
    """Log time and offset of each message of the open chunk, by channel, in write order;
    the channels in the order of their first message in the chunk."""

    def __init__(self) -> None:
        self.runs: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self.loose: dict[int, tuple[array[int], array[int]]] = {}
        self.count = 0

    def add(self, cid: int, stamp: int, offset: int) -> None:
        """One message."""
        loose = self.loose.get(cid)
        if loose is None:
            self.runs.setdefault(cid, [])
            loose = self.loose[cid] = (array('q'), array('q'))
        loose[0].append(stamp)
        loose[1].append(offset)
        self.count += 1

    def add_run(self, cid: int, stamps: np.ndarray, offsets: np.ndarray) -> None:
        """Messages of one channel (arrays of equal length), after those added so far."""
        self._seal(cid)
        self.runs.setdefault(cid, []).append((stamps, offsets))
        self.count += len(stamps)

    def _seal(self, cid: int) -> None:
        loose = self.loose.pop(cid, None)
        if loose is not None:
            self.runs[cid].append((np.frombuffer(loose[0], dtype=np.int64),
                                   np.frombuffer(loose[1], dtype=np.int64)))

    def records(self, first_offset: int) -> tuple[bytes, list[tuple[int, int]]]:
        """The chunk's message index records, and (channel, file offset) of each.

        ``first_offset`` is the file offset at which the first of them will be written.
        """
        parts: list[bytes] = []
        where: list[tuple[int, int]] = []
        pos = first_offset
        for cid in list(self.runs):
            self._seal(cid)
            runs = self.runs[cid]
            entries = np.empty(sum(len(s) for s, _ in runs), dtype=_INDEX_ENTRY)
            entries['t'] = np.concatenate([s for s, _ in runs])
            entries['offset'] = np.concatenate([o for _, o in runs])
            rec = _record(OP_MESSAGE_INDEX, _INDEX_HEAD.pack(cid, entries.nbytes)
                          + entries.tobytes())
            where.append((cid, pos))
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

    def _took(self, stamps: np.ndarray) -> None:
        """Widen the open chunk's time range to ``stamps`` (not empty)."""
        chunk = self.chunk
        chunk.message_start_time = min(chunk.message_start_time, int(stamps.min()))
        chunk.message_end_time = max(chunk.message_end_time, int(stamps.max()))

    def append_rows(self, rows: np.ndarray, ends: np.ndarray, cids: Sequence[int],
                    t_ns: np.ndarray) -> None:
        """Add a block of instants: ``rows`` (uint8, one instant each) holds one record per
        channel ``cids`` (distinct), ending at ``ends`` within the row, all logged at the
        row's ``t_ns``. Written row by row, record by record."""
        n_rows, width = rows.shape
        per_row = len(ends)
        starts = np.concatenate(([0], ends[:-1]))
        flat = rows.reshape(-1)
        total = n_rows * per_row
        m = 0
        while m < total:
            used = self.chunk.bio.tell()
            k0, j0 = divmod(m, per_row)
            base = k0 * width + int(starts[j0])
            x = base + self.chunk_size - used
            k = (x - 1) // width
            f = max(m, k * per_row + int(np.searchsorted(ends, x - k * width, side='left')))
            last = min(f, total - 1)
            k1, j1 = divmod(last, per_row)
            stop = k1 * width + int(ends[j1])
            self.chunk.bio.write(memoryview(flat[base:stop]))
            self._took(t_ns[k0:k1 + 1])
            order = [*range(j0, per_row), *range(j0)]
            for j in order:
                lo = k0 if j >= j0 else k0 + 1
                hi = k1 if j <= j1 else k1 - 1
                if hi < lo:
                    continue
                cid = cids[j]
                at = np.arange(lo, hi + 1, dtype=np.int64) * width + (int(starts[j]) + used
                                                                       - base)
                self.index.add_run(cid, t_ns[lo:hi + 1], at)
                self.channel_stats[cid] += hi + 1 - lo
            if f < total:
                self.close_chunk()
            m = last + 1

    def append_block(self, data: np.ndarray, ends: np.ndarray, cids: np.ndarray,
                     stamps: np.ndarray) -> None:
        """Add message records laid end to end: ``data`` (uint8), the end offset of each
        record in it (increasing), its channel id and its log time (ns)."""
        n = len(ends)
        starts = np.concatenate(([0], ends[:-1]))
        i = 0
        while i < n:
            used = self.chunk.bio.tell()
            base = int(starts[i])
            j = max(i, int(np.searchsorted(ends, base + self.chunk_size - used, side='left')))
            last = min(j, n - 1)
            self.chunk.bio.write(memoryview(data[base:int(ends[last])]))
            mine = slice(i, last + 1)
            ids, at, when = cids[mine], starts[mine] + (used - base), stamps[mine]
            self._took(when)
            order = np.argsort(ids, kind='stable')
            groups = np.split(order, np.flatnonzero(np.diff(ids[order])) + 1)
            for g in sorted(groups, key=lambda g: int(g[0])):
                cid = int(ids[g[0]])
                self.index.add_run(cid, when[g], at[g])
                self.channel_stats[cid] += len(g)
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
