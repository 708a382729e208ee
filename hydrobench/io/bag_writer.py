"""Write bench bags: rosbag2 directories with MCAP storage, without rclpy.

Writing goes through ``rosbags.rosbag2.Writer`` (metadata.yaml, schemas, channels, summary)
on the bench's MCAP storage (``mcap_storage``), with the records built here:

* One message: Float64, FluidPressure, JointState and Clock records are packed with one
  precompiled ``struct`` per layout (``cdr_records``), byte-identical to rosbags' CDR (the
  tests compare them); rosbags' generic serialiser plus a ``BytesIO`` per record costs
  several us a message. Already serialised CDR (a recorder's raw subscription) goes
  through ``write_raw``.
* Many messages: ``write_block`` serialises columns of messages with numpy (about 0.2 us of
  CPU a message), ``write_raw_many`` builds the heads of raw messages with numpy. Both give
  the very file the one-message calls give.
* Crash safety. rosbags keeps a chunk in memory until it passes 1 MiB (a fixed constant)
  and leaves the finished chunk in Python's file buffer. Here the chunk size is an argument
  and every finished chunk is flushed to the OS at once, so a writer killed with SIGKILL
  loses at most the chunk it was filling. No fsync: a power cut can lose more.

Message definitions, type hashes and all reading stay with rosbags' typestore.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from operator import itemgetter
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos

from hydrobench.io.cdr_records import (
    CDR_LE,
    CLOCK_REC,
    FLOAT64_REC,
    NS,
    Column,
    floats,
    fluid_pressure_struct,
    joint_state_layout,
    normalised,
    pack_rows,
)
from hydrobench.io.errors import BagError
from hydrobench.io.mcap_records import OP_MESSAGE
from hydrobench.io.mcap_storage import MSG_HEAD, MSG_OVERHEAD, McapStorage
from hydrobench.io.topics import (
    CLOCK,
    CLOCK_TOPIC,
    FLOAT64,
    FLUID_PRESSURE,
    JOINT_STATE,
    OFFERED_QOS_PROFILES_YAML,
    TOPICS,
)
from hydrobench.io.typestore import is_known, msgdef

DEFAULT_CHUNK_SIZE = 1 << 20
"""Uncompressed MCAP chunk size after which a chunk is closed and flushed (bytes)."""


_BENCH_QOS = parse_qos(OFFERED_QOS_PROFILES_YAML)


class _Rosbag2Writer(Writer):
    """rosbags' rosbag2 writer on ``McapStorage``; the storage keeps the message counts."""

    def __init__(self, path: Path, chunk_size: int) -> None:
        super().__init__(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        self.STORAGE_PLUGINS = {StoragePlugin.MCAP: partial(McapStorage, chunk_size=chunk_size)}

    def close(self) -> None:
        """Take counts and time range from the storage, then write summary and metadata."""
        storage = self.storage
        assert isinstance(storage, McapStorage)
        if storage.has_messages:
            storage.close_chunk()
        self.counts = {cid: storage.channel_stats[cid] for cid in self.counts}
        self.min_timestamp = storage.message_start_time
        self.max_timestamp = storage.message_end_time
        super().close()


RawMessage = tuple[str, str, int, bytes | bytearray | memoryview]
"""(topic, message type, log time ns, CDR bytes with the encapsulation header)."""
_RAW_HEAD = np.dtype([('op', 'u1'), ('length', '<u8'), ('cid', '<u2'), ('seq', '<u4'),
                      ('log', '<u8'), ('pub', '<u8')])
_BLOCK_ROWS = 1 << 14
"""Instants (or messages) serialised at once by ``write_block``: bounds its memory."""


def _rows(column: Column, rows: slice | np.ndarray) -> Column:
    """The messages ``rows`` of a column."""
    return Column(column.topic, column.msgtype, column.t_ns[rows],
                  tuple(None if v is None else v[rows] for v in column.values), column.names,
                  column.frame_id)


def _bad_write(topic: str, t_ns: object, err: Exception) -> ValueError:
    return ValueError(f'cannot write {topic!r} at t_ns={t_ns!r}: {err}')


class BagWriter:
    """Writer of one bench bag (rosbag2 directory, MCAP storage); a context manager.

    Topics are registered on first write with the bench's offered QoS. Times are ns; header
    stamps are set equal to the log time. Leaving the ``with`` block closes the bag, also
    on an exception, so everything written before the error stays readable.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        """Create the bag directory ``path`` (must not exist); chunks of ``chunk_size`` B."""
        if chunk_size <= 0:
            raise ValueError(f'chunk_size must be positive, got {chunk_size}')
        self.path = Path(path)
        try:
            self._writer = _Rosbag2Writer(self.path, chunk_size)
            for key, value in (custom_data or {}).items():
                self._writer.set_custom_data(key, value)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'cannot create bag {self.path}: {err}') from err
        storage = self._writer.storage
        assert isinstance(storage, McapStorage)
        self._storage = storage
        self._append: Callable[[int, int, bytes], None] = storage.append
        self._slots: dict[str, tuple[str, int]] = {}
        self._closed = False

    def __enter__(self) -> BagWriter:
        """Return the open writer."""
        return self

    def __exit__(self, *exc_info: object) -> None:
        """Close the bag, whether or not the block raised."""
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics: name -> message type."""
        return {name: slot[0] for name, slot in self._slots.items()}

    def add_topic(self, name: str, msgtype: str) -> None:
        """Register ``name`` with ``msgtype``; a no-op if already registered the same way."""
        slot = self._slots.get(name)
        if slot is not None:
            if slot[0] != msgtype:
                raise BagError(f'{self.path}: topic {name} is {slot[0]}, not {msgtype}')
            return
        contract = TOPICS.get(name)
        if contract is not None and contract.msgtype != msgtype:
            raise BagError(f'{self.path}: the bench defines {name} as {contract.msgtype}')
        if not is_known(msgtype):
            raise BagError(f'{self.path}: unknown message type {msgtype} for {name}')
        if self._closed:
            raise BagError(f'bag {self.path} is closed')
        text, rihs01 = msgdef(msgtype)
        conn = self._writer.add_connection(
            name, msgtype, msgdef=text, rihs01=rihs01, offered_qos_profiles=_BENCH_QOS
        )
        self._slots[name] = (msgtype, conn.id)

    def _cid(self, topic: str, msgtype: str) -> int:
        """Channel id of ``topic``, registering it as ``msgtype`` on first use."""
        slot = self._slots.get(topic)
        if slot is None:
            self.add_topic(topic, msgtype)
            slot = self._slots[topic]
        if slot[0] != msgtype:
            raise BagError(f'{self.path}: topic {topic} is {slot[0]}, not {msgtype}')
        return slot[1]

    def write_float64(self, topic: str, t_ns: int, value: float) -> None:
        """Write a std_msgs/Float64 ``value`` (unit of the topic) at log time ``t_ns``."""
        slot = self._slots.get(topic)
        cid = slot[1] if slot is not None and slot[0] == FLOAT64 else self._cid(topic, FLOAT64)
        try:
            rec = FLOAT64_REC.pack(OP_MESSAGE, 34, cid, 0, t_ns, t_ns, CDR_LE, value)
        except struct.error as err:
            raise _bad_write(topic, t_ns, err) from err
        self._append(cid, t_ns, rec)

    def write_fluid_pressure(
        self, topic: str, t_ns: int, pressure_pa: float, frame_id: str = ''
    ) -> None:
        """Write a sensor_msgs/FluidPressure (absolute Pa, variance 0) stamped ``t_ns``."""
        slot = self._slots.get(topic)
        if slot is not None and slot[0] == FLUID_PRESSURE:
            cid = slot[1]
        else:
            cid = self._cid(topic, FLUID_PRESSURE)
        rec, frame, length = fluid_pressure_struct(frame_id)
        try:
            sec, nsec = divmod(t_ns, NS)
            data = rec.pack(
                OP_MESSAGE, length, cid, 0, t_ns, t_ns, CDR_LE,
                sec, nsec, len(frame), frame, pressure_pa, 0.0,
            )  # fmt: skip
        except (struct.error, TypeError) as err:
            raise _bad_write(topic, t_ns, err) from err
        self._append(cid, t_ns, data)

    def write_joint_state(
        self,
        topic: str,
        t_ns: int,
        name: str | Sequence[str],
        position: float | Sequence[float] | np.ndarray,
        velocity: float | Sequence[float] | np.ndarray,
        effort: float | Sequence[float] | np.ndarray,
        frame_id: str = '',
    ) -> None:
        """Write a sensor_msgs/JointState (SI units) stamped ``t_ns``; scalars for one joint.

        Each of position, velocity and effort has one entry per name, or none (ROS's
        convention for a quantity that is not measured).
        """
        names = (name,) if isinstance(name, str) else tuple(name)
        try:
            values = (floats(position), floats(velocity), floats(effort))
        except (TypeError, ValueError) as err:
            raise ValueError(f'{topic}: joint values must be numbers: {err}') from err
        counts = (len(values[0]), len(values[1]), len(values[2]))
        if any(n not in (0, len(names)) for n in counts):
            raise ValueError(f'{topic}: {counts} position/velocity/effort for {len(names)} names')
        slot = self._slots.get(topic)
        if slot is not None and slot[0] == JOINT_STATE:
            cid = slot[1]
        else:
            cid = self._cid(topic, JOINT_STATE)
        rec, middle, _ = joint_state_layout(frame_id, names, counts)
        try:
            sec, nsec = divmod(t_ns, NS)
            data = rec.pack(
                OP_MESSAGE, rec.size - 9, cid, 0, t_ns, t_ns, CDR_LE, sec, nsec, *middle,
                counts[0], *values[0], counts[1], *values[1], counts[2], *values[2],
            )  # fmt: skip
        except (struct.error, TypeError) as err:
            raise _bad_write(topic, t_ns, err) from err
        self._append(cid, t_ns, data)

    def write_clock(self, t_ns: int) -> None:
        """Write a rosgraph_msgs/Clock on /clock holding ``t_ns`` and logged at ``t_ns``."""
        slot = self._slots.get(CLOCK_TOPIC.name)
        if slot is not None and slot[0] == CLOCK:
            cid = slot[1]
        else:
            cid = self._cid(CLOCK_TOPIC.name, CLOCK)
        try:
            sec, nsec = divmod(t_ns, NS)
            rec = CLOCK_REC.pack(OP_MESSAGE, 34, cid, 0, t_ns, t_ns, CDR_LE, sec, nsec)
        except (struct.error, TypeError) as err:
            raise _bad_write(CLOCK_TOPIC.name, t_ns, err) from err
        self._append(cid, t_ns, rec)

    def write_raw(
        self, topic: str, msgtype: str, t_ns: int, cdr_bytes: bytes | bytearray | memoryview
    ) -> None:
        """Write a message already serialised as CDR (with its 4-byte encapsulation header).

        This is what an rclpy subscription with ``raw=True`` delivers, so a recorder needs
        no deserialisation.
        """
        data = bytes(cdr_bytes)
        if len(data) < 4 or data[0] != 0 or data[1] > 1:
            raise ValueError(f'{topic}: not a CDR message (bad encapsulation header)')
        cid = self._cid(topic, msgtype)
        try:
            head = MSG_HEAD.pack(OP_MESSAGE, MSG_OVERHEAD + len(data), cid, 0, t_ns, t_ns)
        except struct.error as err:
            raise _bad_write(topic, t_ns, err) from err
        self._append(cid, t_ns, head + data)

    def write_raw_many(self, messages: Sequence[RawMessage]) -> None:
        """``write_raw`` for many ``(topic, msgtype, t_ns, cdr_bytes)``, in their order.

        The MCAP records are built with numpy, several times faster than one call a
        message from a few hundred messages on; the file is the same. A bad message raises
        ValueError after the ones before it are written.
        """
        if self._closed:
            raise BagError(f'bag {self.path} is closed')
        known = {(name, slot[0]) for name, slot in self._slots.items()}
        pairs = zip(map(itemgetter(0), messages), map(itemgetter(1), messages), strict=True)
        if set(pairs) <= known:
            self._append_raw(messages)
            return
        for k, (topic, msgtype, _, _) in enumerate(messages):
            if (topic, msgtype) not in known:
                if k:
                    self._append_raw(messages[:k])
                self.write_raw(*messages[k])
                self.write_raw_many(messages[k + 1:])
                return

    def _append_raw(self, messages: Sequence[RawMessage]) -> None:
        """Messages of registered topics: MCAP records built in bulk, then appended."""
        n = len(messages)
        datas = list(map(itemgetter(3), messages))
        if set(map(type, datas)) != {bytes}:
            datas = [bytes(d) for d in datas]
        lengths = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        try:
            stamps = np.fromiter(map(itemgetter(2), messages), dtype=np.int64, count=n)
        except (OverflowError, TypeError, ValueError):
            stamps = None
        payload = np.frombuffer(b''.join(datas), dtype=np.uint8)
        at = np.cumsum(lengths) - lengths
        if stamps is None or n == 0 or (lengths < 4).any() or (stamps < 0).any() or (
                payload[at] != 0).any() or (payload[at + 1] > 1).any():
            for m in messages:
                self.write_raw(*m)
            return
        cid_of = {name: slot[1] for name, slot in self._slots.items()}
        cids = np.fromiter(map(cid_of.__getitem__, map(itemgetter(0), messages)),
                           dtype=np.uint16, count=n)
        heads = np.zeros(n, dtype=_RAW_HEAD)
        heads['op'] = OP_MESSAGE
        heads['length'] = MSG_OVERHEAD + lengths
        heads['cid'] = cids
        heads['log'] = stamps
        heads['pub'] = stamps
        sizes = MSG_HEAD.size + lengths
        ends = np.cumsum(sizes)
        data = np.empty(int(ends[-1]), dtype=np.uint8)
        where = ((ends - sizes)[:, None] + np.arange(MSG_HEAD.size)).ravel()
        body = np.ones(len(data), dtype=bool)
        body[where] = False
        data[where] = heads.view(np.uint8)
        data[body] = payload
        self._storage.append_block(data, ends, cids, stamps)

    def write_block(self, columns: Sequence[Column]) -> int:
        """Write the messages of several columns in log-time order; return their number.

        Messages at the same time go in the order of ``columns``, and a new topic is
        registered just before its first message, so the file is the same as from writing
        the messages one by one. Serialised with numpy (``cdr_records.pack_rows``).
        """
        if self._closed:
            raise BagError(f'bag {self.path} is closed')
        cols = [c for c in (normalised(c) for c in columns) if len(c.t_ns)]
        if not cols:
            return 0
        cids: list[int | None] = [self._known_cid(c.topic, c.msgtype) for c in cols]
        first = cols[0].t_ns
        distinct = len({c.topic for c in cols}) == len(cols)
        if distinct and all(c.t_ns is first or np.array_equal(c.t_ns, first)
                            for c in cols[1:]):
            start = 0
            if None in cids:
                for k, c in enumerate(cols):
                    cids[k] = cid = self._cid(c.topic, c.msgtype)
                    self._storage.append_rows(*pack_rows([_rows(c, slice(0, 1))], [cid]),
                                              [cid], first[:1])
                start = 1
            ids = [int(c) for c in cids if c is not None]
            for lo in range(start, len(first), _BLOCK_ROWS):
                part = slice(lo, lo + _BLOCK_ROWS)
                rows, ends = pack_rows([_rows(c, part) for c in cols], ids)
                self._storage.append_rows(rows, ends, ids, first[part])
        else:
            self._write_merged(cols, cids)
        return sum(len(c.t_ns) for c in cols)

    def _known_cid(self, topic: str, msgtype: str) -> int | None:
        """Channel id of a registered ``topic`` (checked against ``msgtype``), else None."""
        return self._cid(topic, msgtype) if topic in self._slots else None

    def _write_merged(self, cols: list[Column], cids: list[int | None]) -> None:
        """Columns on different time bases, merged by (time, column); new topics are
        registered at their first message."""
        t_all = np.concatenate([c.t_ns for c in cols])
        which = np.concatenate([np.full(len(c.t_ns), k, dtype=np.int64)
                                for k, c in enumerate(cols)])
        order = np.lexsort((which, t_all))
        position = np.empty_like(order)
        position[order] = np.arange(len(order))
        bases = np.cumsum([0] + [len(c.t_ns) for c in cols])
        news = sorted((int(position[bases[k]:bases[k + 1]].min()), k)
                      for k, cid in enumerate(cids) if cid is None)
        start = 0
        for at, k in [*news, (len(order), -1)]:
            for lo in range(start, at, _BLOCK_ROWS):
                part = order[lo:min(lo + _BLOCK_ROWS, at)]
                self._append_merged(cols, cids, bases, which[part], part - bases[which[part]],
                                    t_all[part])
            if k >= 0:
                cids[k] = self._cid(cols[k].topic, cols[k].msgtype)
            start = at

    def _append_merged(self, cols: list[Column], cids: list[int | None], bases: np.ndarray,
                       which: np.ndarray, index: np.ndarray, t_ns: np.ndarray) -> None:
        """Messages given by column (``which``) and row (``index``), in that order."""
        records = [pack_rows([_rows(c, index[which == k])], [cid])[0] if cid is not None and (
            which == k).any() else None for k, (c, cid) in enumerate(zip(cols, cids,
                                                                          strict=True))]
        sizes = np.array([0 if r is None else r.shape[1] for r in records], dtype=np.int64)
        size_of = sizes[which]
        ends = np.cumsum(size_of)
        data = np.empty(int(ends[-1]), dtype=np.uint8)
        starts = ends - size_of
        for k, rec in enumerate(records):
            if rec is not None:
                data[starts[which == k][:, None] + np.arange(rec.shape[1])] = rec
        ids = np.array([0 if c is None else c for c in cids], dtype=np.uint16)
        self._storage.append_block(data, ends, ids[which], t_ns)

    def flush(self) -> None:
        """Close the open chunk now and hand it to the OS, e.g. before a risky step."""
        if self._closed:
            raise BagError(f'bag {self.path} is closed')
        self._storage.flush()

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._append = self._refuse
        try:
            self._writer.close()
        except (WriterError, OSError) as err:
            self._writer.abort()
            raise BagError(f'cannot finish bag {self.path}: {err}') from err

    def _refuse(self, cid: int, timestamp: int, record: bytes) -> None:
        raise BagError(f'bag {self.path} is closed')
