"""MCAP read chunk by chunk, without rosbags' per-message objects.

The values of the bench's message types (Float64, Float32, FluidPressure, JointState) are
gathered with numpy straight from the decompressed chunk, any other type is deserialised
with rosbags from the schema stored in the file. Memory stays at one chunk plus the
requested series (16 bytes a sample, twice that while a read completes). A truncated MCAP
is read up to its last intact chunk and the loss is reported.
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.io import topics as T
from hydrobench.io.mcap_records import (
    MCAP_MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
    CompressionError,
    TruncatedError,
    chunk_records,
    str_at,
)
from hydrobench.io.measurement import NS, MeasurementError, one_line
from hydrobench.model.errors import HydrobenchError


@dataclass(frozen=True)
class FieldSpec:
    """A scalar inside a message: attribute path, then an index or a joint name."""

    attrs: tuple[str, ...]
    index: int | None = None
    joint: str | None = None

    @classmethod
    def parse(cls, text: str | None, msgtype: str, where: str) -> FieldSpec:
        if not text:
            default = {T.FLOAT64: 'data', 'std_msgs/msg/Float32': 'data',
                       T.FLUID_PRESSURE: 'fluid_pressure'}.get(msgtype)
            if default is None:
                raise MeasurementError(f'{where}: give field (which value of '
                                       f'{msgtype or "a message without a type name"})')
            text = default
        match = re.fullmatch(r'([A-Za-z_][\w.]*)(?:\[\s*([^\]]+?)\s*\])?', text)
        if match is None:
            raise MeasurementError(f'{where}: field {text!r} is not a field path such as '
                                   "'data', 'position[0]' or 'position[piston]'")
        attrs = tuple(match.group(1).split('.'))
        sub = match.group(2)
        if sub is None:
            if msgtype == T.JOINT_STATE and attrs[0] in ('position', 'velocity', 'effort'):
                return cls(attrs, index=0)
            return cls(attrs)
        if re.fullmatch(r'-?\d+', sub):
            return cls(attrs, index=int(sub))
        return cls(attrs, joint=sub.strip('\'"'))

    def text(self) -> str:
        sub = f'[{self.index}]' if self.index is not None else (
            f'[{self.joint}]' if self.joint else '')
        return '.'.join(self.attrs) + sub

    def getter(self) -> Callable[[Any], float | None]:
        """Function reading this scalar out of a deserialised message (None if absent)."""
        attrs, index, joint = self.attrs, self.index, self.joint

        def get(msg: Any) -> float | None:
            value = msg
            for a in attrs:
                value = getattr(value, a)
            if joint is not None:
                names = list(msg.name)
                if joint not in names:
                    return None
                value = value[names.index(joint)] if len(value) > names.index(joint) else None
            elif index is not None:
                value = value[index] if -len(value) <= index < len(value) else None
            return None if value is None else float(value)

        return get


@dataclass
class Request:
    key: str
    topic: str
    spec_text: str | None
    spec: FieldSpec | None = None
    times: list[np.ndarray] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)


_HEAD = struct.Struct('<BQ')
_HEAD_CID = struct.Struct('<BQH')
FLOAT32 = 'std_msgs/msg/Float32'


def _stride(pos: np.ndarray, size: int) -> tuple[int, list[int]]:
    """(spacing, run starts) of positions evenly spaced, at least ``size`` apart, but for a
    few jumps (another record between two messages of a channel); (0, []) otherwise."""
    n = len(pos)
    if n > 2:
        step = int(pos[1] - pos[0])
        if step >= size:
            if int(pos[-1] - pos[0]) == step * (n - 1) and (np.diff(pos) == step).all():
                return step, [0]
            jumps = np.flatnonzero(np.diff(pos) != step)
            if len(jumps) <= _MAX_JUMPS:
                return step, [0, *(jumps + 1).tolist()]
    return 0, []


_MAX_JUMPS = 16
"""Jumps in the spacing of a channel's messages read as separate strided runs."""
_BATCH_CHUNKS = 8
"""Chunks whose values are extracted together (a chunk is about 1 MiB)."""
_NONE = np.zeros(0, dtype=np.int64)


def _runs(pos: np.ndarray, starts: list[int]) -> list[tuple[int, int]]:
    """(first, stop) index ranges of the runs beginning at ``starts``."""
    return list(zip(starts, [*starts[1:], len(pos)], strict=True))


def _bytes_at(buf: np.ndarray, pos: np.ndarray, size: int) -> np.ndarray:
    """The ``size`` bytes at each of the positions ``pos`` of ``buf``: (len(pos), size).

    Evenly spaced positions (a channel of fixed-size messages written tick by tick) are
    read as strided views, one per run between jumps; others byte column by byte column.
    """
    step, starts = _stride(pos, size)
    if len(starts) == 1:
        return np.lib.stride_tricks.as_strided(buf[int(pos[0]):], shape=(len(pos), size),
                                               strides=(step, 1), writeable=False)
    out = np.empty((len(pos), size), dtype=np.uint8)
    if step:
        for lo, hi in _runs(pos, starts):
            out[lo:hi] = np.lib.stride_tricks.as_strided(
                buf[int(pos[lo]):], shape=(hi - lo, size), strides=(step, 1), writeable=False)
        return out
    for k in range(size):
        out[:, k] = buf[pos + k]
    return out


def _gather(buf: np.ndarray, pos: np.ndarray, dtype: str,
            stride: tuple[int, list[int]] | None = None) -> np.ndarray:
    """Values of ``dtype`` at byte positions ``pos`` of ``buf`` (unaligned reads);
    ``stride``: ``_stride(pos, 8)`` when already found (for these positions shifted)."""
    size = np.dtype(dtype).itemsize
    step, starts = _stride(pos, size) if stride is None else stride
    if step:
        return np.concatenate([
            np.ndarray((hi - lo,), dtype=dtype, buffer=buf, offset=int(pos[lo]),
                       strides=(step,)) for lo, hi in _runs(pos, starts)])
    if size == 8 and len(pos) and int(pos.min()) >= 0 and int(pos.max()) + 16 <= len(buf):
        return _words_at(buf, pos).view(dtype)
    return _bytes_at(buf, pos, size).view(dtype).ravel()


def _words_at(buf: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """The 8 bytes at each of the positions ``pos`` of ``buf`` as one little-endian word,
    from the two aligned words around each (positions at least 16 bytes before the end):
    the same bits as :func:`_bytes_at`, in a few whole-array operations."""
    words = buf[:(len(buf) - 8) // 8 * 8 + 8].view('<u8')
    shift = ((pos & 7) << 3).astype(np.uint64)
    q = pos >> 3
    low = words[q] >> shift
    high = (words[q + 1] << np.uint64(1)) << (np.uint64(63) - shift)  # shifts below 64
    return (low | high).astype('<u8', copy=False)


class _Channel:
    """A channel of the MCAP file and how to read the requested values of it."""

    def __init__(self, cid: int, topic: str, encoding: str, msgtype: str, schema: tuple[str, str]
                 ) -> None:
        self.cid = cid
        self.topic = topic
        self.encoding = encoding
        self.msgtype = msgtype
        self.schema = schema
        self.requests: list[Request] = []
        self._store: Any = None

    def deserialize(self, data: bytes) -> Any:
        """A rosbags message object built from the schema stored in the file."""
        if self._store is None:
            from hydrobench.io.typestore import schema_store

            encoding, text = self.schema
            try:
                self._store = schema_store(self.msgtype, encoding, text)
            except ValueError as err:
                raise MeasurementError(f'{err} of {self.topic}') from err
        return self._store.deserialize_cdr(data, self.msgtype)


class McapScan:
    """One pass over an MCAP file: topics, and the values of ``requests``."""

    def __init__(self, path: Path, requests: list[Request]) -> None:
        self.path = path
        self.requests = requests
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, _Channel] = {}
        self.messages = 0
        self.last_ns: int | None = None
        self.truncated = False
        self.intact = 0
        self.size = 0
        self.undecodable: dict[str, tuple[int, str]] = {}
        """Topic -> (messages left out because they could not be decoded, the first error)."""
        self.counts: dict[int, int] = {}
        self.first_ns: dict[int, int] = {}
        self.last_by_cid: dict[int, int] = {}
        self._batch: list[tuple[bytes | memoryview, dict[int, np.ndarray]]] = []

    def _open(self) -> Any:
        try:
            fobj = self.path.open('rb')
        except OSError as err:
            raise MeasurementError(f'{self.path}: cannot open ({err.strerror or err})') from err
        self.size = os.fstat(fobj.fileno()).st_size
        magic = fobj.read(8)
        if self.size == 0:
            fobj.close()
            raise MeasurementError(f'{self.path}: the file is empty')
        if magic != MCAP_MAGIC:
            fobj.close()
            raise MeasurementError(f'{self.path}: not an MCAP file (bad magic bytes)')
        return fobj

    def topics(self) -> dict[str, str]:
        """Topic -> message type, from the summary or the first chunks holding channels."""
        with self._open() as fobj:
            summary = self._summary_channels(fobj)
            if summary is not None:
                return summary
        self.run(topics_only=True)
        return {c.topic: c.msgtype for c in self.channels.values()}

    def _summary_channels(self, fobj: Any) -> dict[str, str] | None:
        """Channels from the summary section, or None when there is none (or it is bad)."""
        try:
            from mcap.reader import make_reader

            fobj.seek(0)
            summary = make_reader(fobj).get_summary()
        except Exception:  # noqa: BLE001 - any failure means: scan instead
            return None
        if summary is None:
            return None
        self.check_profile(fobj)
        return {ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas
                else '' for ch in summary.channels.values()}

    def check_profile(self, fobj: Any) -> None:
        fobj.seek(8)
        head = fobj.read(9)
        if len(head) < 9:
            return
        op, length = _HEAD.unpack(head)
        if op != OP_HEADER:
            return
        body = fobj.read(min(length, 4096))
        try:
            profile, _ = str_at(body, 0)
        except TruncatedError:
            return
        if profile not in ('ros2', ''):
            raise MeasurementError(
                f'{self.path}: an MCAP file of profile {profile!r}; hydrobench reads ROS 2 '
                "recordings (profile 'ros2', CDR messages)")

    def run(self, topics_only: bool = False, count: bool = False,
            max_chunks: int | None = None) -> None:
        """Read the file to its data end (or its last intact record, or ``max_chunks``).

        A chunk is handled once the message index records that follow it are in: with
        them its messages are located without looking at each record.
        """
        chunks = 0
        with self._open() as fobj:
            self.check_profile(fobj)
            fobj.seek(8)
            pos = 8
            pending: tuple[bytes, int] | None = None
            indexes: dict[int, np.ndarray] = {}
            try:
                while True:
                    head = fobj.read(9)
                    if len(head) < 9:
                        self.truncated = True
                        break
                    op, length = _HEAD.unpack(head)
                    if length > self.size - pos - 9:
                        self.truncated = True
                        break
                    if op == OP_MESSAGE_INDEX and pending is not None:
                        body = fobj.read(length)
                        if len(body) >= 6:
                            (cid, size) = struct.unpack_from('<HI', body, 0)
                            # whole (time, offset) pairs only: a damaged size may cut one
                            entries = np.frombuffer(body, dtype='<u8', count=min(
                                size, len(body) - 6) // 16 * 2, offset=6).reshape(-1, 2)
                            indexes[cid] = entries[:, 1].astype(np.int64)
                        pos += 9 + length
                        continue
                    if pending is not None:
                        self._chunk_messages(pending[0], indexes, topics_only, count,
                                             pending[1])
                        pending, indexes = None, {}
                        self.intact = pos
                        chunks += 1
                    if op in (OP_DATA_END, OP_FOOTER) or (
                            max_chunks is not None and chunks >= max_chunks):
                        break
                    if op not in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK):
                        fobj.seek(length, os.SEEK_CUR)
                        pos += 9 + length
                        self.intact = pos
                        continue
                    body = fobj.read(length)
                    if op == OP_CHUNK:
                        pending = (self._chunk(body), pos)
                    else:
                        self._flush(count)
                        self._records(head + body + b'\0\0', topics_only, count)
                    pos += 9 + length
                    if pending is None:
                        self.intact = pos
                if pending is not None:
                    self._chunk_messages(pending[0], indexes, topics_only, count, pending[1])
                    self.intact = pos
            except TruncatedError:
                self.truncated = True
            finally:
                self._flush(count)

    def _chunk_messages(self, records: bytes | memoryview, indexes: dict[int, np.ndarray],
                        topics_only: bool, count: bool, where: int) -> None:
        """Handle one chunk's records: by its message indexes when they cover it all.

        Each channel's indexed records are checked where they are (a few strided reads: a
        channel written tick by tick is evenly spaced) to be messages of that channel; all
        together, in file order, they must tile the chunk.
        """
        self.intact = where
        n = len(records)
        arr = np.frombuffer(records, dtype=np.uint8)
        if indexes and all(cid in self.channels for cid in indexes):
            mine = {cid: np.sort(o, kind='stable') for cid, o in indexes.items()}
            every = np.concatenate(list(mine.values()))
            order = np.argsort(every, kind='stable')  # merges the channels' runs
            offs = every[order]
            strides = {cid: _stride(o, 8) for cid, o in mine.items()}
            if len(offs) and offs[0] >= 0 and offs[-1] + 31 <= n and all(
                    (_gather(arr, o, 'u1', strides[cid]) == OP_MESSAGE).all()
                    and (_gather(arr, o + 9, '<u2', strides[cid]) == cid).all()
                    for cid, o in mine.items()):
                lengths = np.concatenate([_gather(arr, o + 1, '<u8', strides[cid])
                                          for cid, o in mine.items()]).astype(np.int64)[order]
                tiles = int((9 + lengths).sum()) == n and int(offs[-1] + 9 + lengths[-1]) == n
                if tiles and (offs[1:] >= offs[:-1] + 9 + lengths[:-1]).all():
                    self.messages += len(offs)
                    if topics_only:
                        return
                    self._batch.append((records, mine))
                    if len(self._batch) >= _BATCH_CHUNKS:
                        self._flush(count)
                    return
        self._flush(count)
        self._records(b''.join((records, b'\0\0')), topics_only, count)

    def _flush(self, count: bool) -> None:
        """Extract the values of the chunks batched so far, as one buffer: a channel's
        messages then make one strided run per chunk, read in a few numpy calls."""
        if not self._batch:
            return
        batch, self._batch = self._batch, []
        records = b''.join([*(r for r, _ in batch), b'\0\0'])  # the one copy
        bases = np.cumsum([0, *(len(r) for r, _ in batch[:-1])]).tolist()
        arr = np.frombuffer(records, dtype=np.uint8)
        for cid, ch in self.channels.items():
            if ch.requests or count:
                parts = [o + base for (_, mine), base in zip(batch, bases, strict=True)
                         if len(o := mine.get(cid, _NONE))]
                if parts:
                    self._extract(ch, arr, parts[0] if len(parts) == 1 else
                                  np.concatenate(parts), count)

    def _chunk(self, body: bytes) -> bytes | memoryview:
        """A chunk's records (a view of ``body`` when stored uncompressed: the batch that
        gathers them, padded by two bytes so that a channel id can always be read, is
        their one copy)."""
        try:
            return chunk_records(memoryview(body))
        except CompressionError as err:
            raise MeasurementError(f'{self.path}: {err}') from err

    def _records(self, buf: bytes, topics_only: bool, count: bool) -> None:
        """Handle the records of ``buf`` (a chunk's content, padded by two bytes)."""
        n = len(buf) - 2
        pos = 0
        unpack = _HEAD_CID.unpack_from
        offsets: dict[int, list[int]] = {cid: [] for cid, ch in self.channels.items()
                                         if ch.requests or count}
        while pos + 9 <= n:
            op, length, cid = unpack(buf, pos)
            if pos + 9 + length > n:
                raise TruncatedError
            if op == OP_MESSAGE:
                lst = offsets.get(cid)
                if lst is not None:
                    lst.append(pos)
                elif cid not in self.channels:
                    raise MeasurementError(f'{self.path}: message on channel {cid} before its '
                                           'channel record (corrupt file)')
                self.messages += 1
            elif op == OP_SCHEMA:
                self._schema(buf[pos + 9:pos + 9 + length])
            elif op == OP_CHANNEL:
                ch = self._channel(buf[pos + 9:pos + 9 + length])
                if ch.requests or count:
                    offsets[ch.cid] = []
            pos += 9 + length
        if pos != n:
            raise TruncatedError
        if topics_only:
            return
        arr = np.frombuffer(buf, dtype=np.uint8)
        for cid, offs in offsets.items():
            if offs:
                self._extract(self.channels[cid], arr, np.asarray(offs, dtype=np.int64), count)

    def _schema(self, body: bytes) -> None:
        if len(body) < 2:  # a record cut short, as str_at takes a string cut short
            raise TruncatedError
        (sid,) = struct.unpack_from('<H', body, 0)
        name, pos = str_at(body, 2)
        encoding, pos = str_at(body, pos)
        text, _ = str_at(body, pos)
        self.schemas[sid] = (name, encoding, text)

    def _channel(self, body: bytes) -> _Channel:
        if len(body) < 4:
            raise TruncatedError
        cid, sid = struct.unpack_from('<HH', body, 0)
        topic, pos = str_at(body, 4)
        encoding, _ = str_at(body, pos)
        name, sencoding, text = self.schemas.get(sid, ('', '', ''))
        ch = _Channel(cid, topic, encoding, name, (sencoding, text))
        self.channels[cid] = ch
        ch.requests = [r for r in self.requests if r.topic == topic]
        if ch.requests and encoding != 'cdr':
            raise MeasurementError(
                f'{self.path}: topic {topic} is encoded {encoding!r}; hydrobench reads ROS 2 '
                'recordings (CDR messages)')
        return ch

    def _extract(self, ch: _Channel, buf: np.ndarray, offs: np.ndarray, count: bool) -> None:
        """Append the times and requested values of the messages at ``offs``."""
        stride = _stride(offs, 8)
        t_ns = _gather(buf, offs + 15, '<u8', stride).astype(np.int64)
        self.last_ns = int(t_ns.max()) if self.last_ns is None else max(self.last_ns,
                                                                        int(t_ns.max()))
        if count:
            self.counts[ch.cid] = self.counts.get(ch.cid, 0) + len(offs)
            lo, hi = int(t_ns.min()), int(t_ns.max())
            self.first_ns[ch.cid] = min(self.first_ns.get(ch.cid, lo), lo)
            self.last_by_cid[ch.cid] = max(self.last_by_cid.get(ch.cid, hi), hi)
        if not ch.requests:
            return
        start = offs + 31
        plen = _gather(buf, offs + 1, '<u8', stride).astype(np.int64) - 22
        little = _gather(buf, start + 1, 'u1', stride) == 1
        joint: dict[str, Any] = {}
        for req in ch.requests:
            assert req.spec is not None
            decided, present, values = _fast_values(ch.msgtype, req.spec, buf, start, plen,
                                                    little, joint)
            slow = np.flatnonzero(~decided)
            if len(slow):
                get = req.spec.getter()
                for i in slow:
                    p, n = int(start[i]), int(plen[i])
                    try:
                        value = get(ch.deserialize(buf[p:p + n].tobytes()))
                    except HydrobenchError:
                        raise
                    except AttributeError as err:
                        raise MeasurementError(
                            f'{self.path}: {ch.topic} ({ch.msgtype}) has no field '
                            f'{req.spec.text()!r}') from err
                    except Exception as err:  # noqa: BLE001 - rosbags' many failure types
                        # one bad message (a foreign publisher's bytes) costs that message
                        count, first = self.undecodable.get(ch.topic, (0, one_line(err)))
                        self.undecodable[ch.topic] = (count + 1, first)
                        continue
                    if value is not None:
                        present[i] = True
                        values[i] = value
            every = bool(present.all())
            req.times.append(t_ns if every else t_ns[present])
            req.values.append(values if every else values[present])

    def decode_report(self) -> list[str]:
        """One line per topic with messages that could not be decoded (left out)."""
        return [f'{self.path}: left out {count} {topic} message(s) that could not be '
                f'decoded ({first})' for topic, (count, first) in self.undecodable.items()]

    def loss_report(self, meta: dict[str, Any] | None, read: int) -> str:
        """What a truncated file lost, in bytes and (with metadata) messages."""
        lost = self.size - self.intact
        if lost == 0:
            text = (f'{self.path} ends after its last complete record, without a summary (its '
                    f'writer did not finish): read {read} messages')
            if self.last_ns is not None:
                text += f' up to t = {self.last_ns / NS:.9f} s'
            total = meta.get('message_count') if isinstance(meta, dict) else None
            if isinstance(total, int) and total > read:
                text += f', {total - read} of {total} messages lost'
            return text
        text = (f'{self.path} is truncated or damaged: read {read} messages'
                + (f' up to t = {self.last_ns / NS:.9f} s' if self.last_ns is not None else '')
                + f'; the last {lost} of {self.size} bytes ({100 * lost / max(self.size, 1):.1f}'
                ' %) could not be read')
        total = meta.get('message_count') if isinstance(meta, dict) else None
        if isinstance(total, int) and total >= read:
            text += f', {total - read} of {total} messages lost'
        return text


def _fast_values(msgtype: str, spec: FieldSpec, buf: np.ndarray, start: np.ndarray,
                 plen: np.ndarray, little: np.ndarray, joint: dict[str, Any] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(decided, present, values) of a field for the messages at ``start``.

    ``decided`` marks the messages read here (the rest go the slow way), ``present`` those
    that hold the field (a JointState may lack a joint or leave an array empty). ``joint``
    keeps a JointState layout found for one field of these messages for the next.
    """
    n = len(start)
    values = np.full(n, np.nan)
    decided = np.zeros(n, dtype=bool)
    plain = spec.index is None and spec.joint is None
    if msgtype in (T.FLOAT64, FLOAT32) and spec.attrs == ('data',) and plain:
        size = 8 if msgtype == T.FLOAT64 else 4
        decided = little & (plen == 4 + size)
        _put(values, decided, buf, start + 4, '<f8' if size == 8 else '<f4')
        return decided, decided.copy(), values
    if msgtype == T.FLUID_PRESSURE and spec.attrs in (('fluid_pressure',), ('variance',)) \
            and plain:
        flen = np.zeros(n, dtype=np.int64)
        decided = little & (plen >= 16)
        _put(flen, decided, buf, start + 12, '<u4')
        off = 4 + (12 + flen + 7) // 8 * 8 + (8 if spec.attrs[0] == 'variance' else 0)
        decided &= off + 8 <= plen
        _put(values, decided, buf, start + off, '<f8')
        return decided, decided.copy(), values
    if msgtype == T.JOINT_STATE and len(spec.attrs) == 1 and spec.attrs[0] in JOINT_ARRAYS \
            and (spec.index is None or spec.index >= 0):
        if joint is None:
            return _joint_values(spec, buf, start, plen, little, values)
        if 'rows' not in joint:
            joint['rows'] = _joint_rows(buf, start, plen, little)
        return _joint_values(spec, buf, start, plen, little, values, joint['rows'])
    return decided, decided.copy(), values


def _put(out: np.ndarray, where: np.ndarray, buf: np.ndarray, pos: np.ndarray, dtype: str
         ) -> None:
    """``out[where] = _gather(buf, pos[where], dtype)``, without the selections when every
    message is taken (as in a bench's own bags)."""
    if where.all():
        out[:] = _gather(buf, pos, dtype)
    else:
        out[where] = _gather(buf, pos[where], dtype)


JOINT_ARRAYS = ('position', 'velocity', 'effort')


def _joint_layout(raw: bytes) -> tuple[list[str], int, dict[str, tuple[int, int, int]]] | None:
    """Names, end of the names, and per array (count position, data offset, count) of a
    little-endian CDR JointState (``raw`` includes the 4-byte encapsulation header)."""
    try:
        pos = 12
        (flen,) = struct.unpack_from('<I', raw, pos)
        pos += 4 + flen
        pos += -(pos - 4) % 4
        (count,) = struct.unpack_from('<I', raw, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += -(pos - 4) % 4
            (slen,) = struct.unpack_from('<I', raw, pos)
            names.append(raw[pos + 4:pos + 3 + slen].decode('utf-8', errors='replace'))
            pos += 4 + slen
        names_end = pos
        arrays = {}
        for name in JOINT_ARRAYS:
            pos += -(pos - 4) % 4
            count_pos = pos
            (k,) = struct.unpack_from('<I', raw, pos)
            pos += 4
            if k:
                pos += -(pos - 4) % 8
            arrays[name] = (count_pos, pos, k)
            pos += 8 * k
    except struct.error:
        return None
    if pos > len(raw):
        return None
    return names, names_end, arrays


def _joint_rows(buf: np.ndarray, start: np.ndarray, plen: np.ndarray, little: np.ndarray
                ) -> tuple[np.ndarray, list[str], dict[str, tuple[int, int, int]]] | None:
    """The messages laid out as the first little-endian one (same length, frame id, joint
    names and array sizes), with that layout; None when it cannot be read."""
    if not little.any():
        return None
    first = int(np.argmax(little))
    p0, n0 = int(start[first]), int(plen[first])
    layout = _joint_layout(buf[p0:p0 + n0].tobytes())
    if layout is None:
        return None
    names, names_end, arrays = layout
    rows = np.flatnonzero(little & (plen == n0))
    ref = buf[p0 + 12:p0 + names_end]
    if len(ref):
        same = (_bytes_at(buf, start[rows] + 12, len(ref)) == ref).all(axis=1)
        rows = rows[same]
    for count_pos, _, k in arrays.values():
        rows = rows[_gather(buf, start[rows] + count_pos, '<u4') == k]
    return rows, names, arrays


def _joint_values(spec: FieldSpec, buf: np.ndarray, start: np.ndarray, plen: np.ndarray,
                  little: np.ndarray, values: np.ndarray,
                  laid: tuple[np.ndarray, list[str], dict[str, tuple[int, int, int]]] | None
                  = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """JointState values: the layout of the first message, checked on all with numpy
    (``laid``: ``_joint_rows`` of these messages, when already found for another field).

    A message whose length, frame id, joint names or array sizes differ from the first
    one's is left to the slow path.
    """
    decided = np.zeros(len(start), dtype=bool)
    present = np.zeros(len(start), dtype=bool)
    if laid is None:
        laid = _joint_rows(buf, start, plen, little)
    if laid is None:
        return decided, present, values
    rows, names, arrays = laid
    decided[rows] = True
    _, offset, count = arrays[spec.attrs[0]]
    if spec.joint is not None:
        if spec.joint not in names:
            return decided, present, values
        index = names.index(spec.joint)
    else:
        index = spec.index or 0
    if index < count:
        present[rows] = True
        values[rows] = _gather(buf, start[rows] + offset + 8 * index, '<f8')
    return decided, present, values
