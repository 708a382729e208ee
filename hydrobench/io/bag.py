"""Write and read bench bags: rosbag2 directories with MCAP storage, without rclpy.

Writing goes through ``rosbags.rosbag2.Writer`` (metadata.yaml, schemas, channels, summary)
with two changes to its MCAP storage, both needed by the bench:

* Speed. rosbags serialises through generic message objects (about 3 us for a Float64,
  5.5 us for a FluidPressure, ~20 us for a JointState) and then builds each MCAP record in a
  fresh ``BytesIO`` (another 4.5 us). The offline simulator writes ~13 topics at 1 kHz, so
  Float64, FluidPressure, JointState and Clock records are packed here with one
  precompiled ``struct`` per layout, byte-identical to rosbags' CDR (the tests compare
  them), and appended straight to the open chunk. Message definitions, type hashes and all
  reading stay with rosbags' typestore.
* Crash safety. rosbags keeps a chunk in memory until it passes 1 MiB (a fixed constant)
  and leaves the finished chunk in Python's file buffer. Here the chunk size is an argument
  and every finished chunk is flushed to the OS at once, so a writer killed with SIGKILL
  loses at most the chunk it was filling. No fsync: a power cut can lose more.

A killed writer leaves no metadata.yaml and no MCAP summary; ``recover_bag`` rebuilds a
complete bag from the chunks that did reach the file, like ``ros2 bag reindex``.
"""

from __future__ import annotations

import os
import shutil
import struct
import sys
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import cache, lru_cache, partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
from lz4.frame import decompress as lz4_decompress
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.serde import SerdeError
from rosbags.typesys import (
    Stores,
    TypesysError,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)

from hydrobench.io.errors import BagError
from hydrobench.io.topics import (
    CLOCK,
    CLOCK_TOPIC,
    FLOAT64,
    FLUID_PRESSURE,
    JOINT_STATE,
    OFFERED_QOS_PROFILES_YAML,
    TOPICS,
)

if sys.version_info >= (3, 14):
    from compression import zstd
else:
    from backports import zstd

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2.enums import CompressionMode

DEFAULT_CHUNK_SIZE = 1 << 20
"""Uncompressed MCAP chunk size after which a chunk is closed and flushed (bytes)."""

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
"""Message definitions of ROS 2 Kilted, the distribution of the rclpy 9 wheels we run."""

_BENCH_QOS = parse_qos(OFFERED_QOS_PROFILES_YAML)
_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_DATA_END = 2, 3, 4, 5, 6, 15
_CDR_LE = b'\x00\x01\x00\x00'
_NS_PER_S = 1_000_000_000

# MCAP message record: opcode, record length, channel id, sequence, log time, publish time.
_MSG_HEAD = struct.Struct('<BQHIQQ')
_MSG_OVERHEAD = _MSG_HEAD.size - 9
_FLOAT64_REC = struct.Struct('<BQHIQQ4sd')
_CLOCK_REC = struct.Struct('<BQHIQQ4siI')

_READ_ERRORS = (
    AnyReaderError,
    ReaderError,
    SerdeError,
    TypesysError,
    OSError,
    ValueError,
    KeyError,
    IndexError,
    struct.error,
)


class _McapStorage(McapWriter):
    """rosbags' MCAP storage with a chosen chunk size, a fast append and a flush per chunk."""

    def __init__(self, path: Path, compression: CompressionMode, *, chunk_size: int) -> None:
        super().__init__(path, compression)
        self.chunk_size = chunk_size
        self.bio.flush()

    def append(self, cid: int, timestamp: int, record: bytes) -> None:
        """Add one complete MCAP message record to the open chunk (timestamp in ns)."""
        chunk = self.chunk
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(record)
        self.channel_stats[cid] += 1
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        if bio.tell() >= self.chunk_size:
            self.close_chunk()

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write serialised message ``data`` (rosbags' storage interface)."""
        head = _MSG_HEAD.pack(
            _OP_MESSAGE, _MSG_OVERHEAD + len(data), connection.id, 0, timestamp, timestamp
        )
        self.append(connection.id, timestamp, head + bytes(data))

    def close_chunk(self) -> None:
        """Write the open chunk and its message indexes, then hand them to the OS."""
        chunk = self.chunk
        if chunk.msgs:
            self.message_start_time = min(self.message_start_time, chunk.message_start_time)
            self.message_end_time = max(self.message_end_time, chunk.message_end_time)
        super().close_chunk()
        self.bio.flush()

    def flush(self) -> None:
        """Close the open chunk early if it holds messages; flush the file buffer."""
        if self.chunk.msgs:
            self.close_chunk()
        else:
            self.bio.flush()


class _Rosbag2Writer(Writer):
    """rosbags' rosbag2 writer on ``_McapStorage``; the storage keeps the message counts."""

    def __init__(self, path: Path, chunk_size: int) -> None:
        super().__init__(path, version=Writer.VERSION_LATEST, storage_plugin=StoragePlugin.MCAP)
        self.STORAGE_PLUGINS = {StoragePlugin.MCAP: partial(_McapStorage, chunk_size=chunk_size)}

    def close(self) -> None:
        """Take counts and time range from the storage, then write summary and metadata."""
        storage = self.storage
        assert isinstance(storage, _McapStorage)
        if storage.chunk.msgs:
            storage.close_chunk()
        self.counts = {cid: storage.channel_stats[cid] for cid in self.counts}
        self.min_timestamp = storage.message_start_time
        self.max_timestamp = storage.message_end_time
        super().close()


@cache
def _msgdef(msgtype: str) -> tuple[str, str]:
    """Message definition text and RIHS01 hash of a Kilted type."""
    return TYPESTORE.generate_msgdef(msgtype, ros_version=2)[0], TYPESTORE.hash_rihs01(msgtype)


@lru_cache(maxsize=256)
def _fluid_pressure_struct(frame_id: str) -> tuple[struct.Struct, bytes, int]:
    """Record layout of a FluidPressure with this frame_id: struct, frame bytes, length."""
    frame = frame_id.encode() + b'\x00'
    pad = -(12 + len(frame)) % 8
    rec = struct.Struct(f'<BQHIQQ4siII{len(frame)}s{pad}xdd')
    return rec, frame, rec.size - 9


def _floats(x: float | Sequence[float] | np.ndarray) -> tuple[float, ...]:
    """Joint values as a flat tuple; a scalar is one joint."""
    if isinstance(x, float | int):
        return (x,)
    if np.ndim(x) == 0:
        return (float(x),)  # type: ignore[arg-type]
    if np.ndim(x) > 1:
        raise ValueError('expected a scalar or a 1-D sequence')
    return tuple(np.asarray(x, dtype=np.float64).tolist())


@lru_cache(maxsize=256)
def _joint_state_layout(
    frame_id: str, names: tuple[str, ...], counts: tuple[int, int, int]
) -> tuple[struct.Struct, tuple[object, ...]]:
    """Record layout of a JointState: struct and the packed values between stamp and arrays.

    CDR aligns each primitive to its size, counted from the end of the encapsulation header.
    """
    fmt = ['<BQHIQQ4siI']
    pos = 8
    middle: list[object] = []

    def align(size: int) -> None:
        nonlocal pos
        if pad := -pos % size:
            fmt.append(f'{pad}x')
            pos += pad

    for text in (frame_id, None, *names):
        align(4)
        if text is None:
            fmt.append('I')
            middle.append(len(names))
            pos += 4
            continue
        raw = text.encode() + b'\x00'
        fmt.append(f'I{len(raw)}s')
        middle += [len(raw), raw]
        pos += 4 + len(raw)
    for count in counts:
        align(4)
        fmt.append('I')
        pos += 4
        if count:
            align(8)
            fmt.append(f'{count}d')
            pos += 8 * count
    return struct.Struct(''.join(fmt)), tuple(middle)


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
        assert isinstance(storage, _McapStorage)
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
        if msgtype not in TYPESTORE.fielddefs:
            raise BagError(f'{self.path}: unknown message type {msgtype} for {name}')
        if self._closed:
            raise BagError(f'bag {self.path} is closed')
        msgdef, rihs01 = _msgdef(msgtype)
        conn = self._writer.add_connection(
            name, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=_BENCH_QOS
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
            rec = _FLOAT64_REC.pack(_OP_MESSAGE, 34, cid, 0, t_ns, t_ns, _CDR_LE, value)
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
        rec, frame, length = _fluid_pressure_struct(frame_id)
        try:
            sec, nsec = divmod(t_ns, _NS_PER_S)
            data = rec.pack(
                _OP_MESSAGE, length, cid, 0, t_ns, t_ns, _CDR_LE,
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
            values = (_floats(position), _floats(velocity), _floats(effort))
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
        rec, middle = _joint_state_layout(frame_id, names, counts)
        try:
            sec, nsec = divmod(t_ns, _NS_PER_S)
            data = rec.pack(
                _OP_MESSAGE, rec.size - 9, cid, 0, t_ns, t_ns, _CDR_LE, sec, nsec, *middle,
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
            sec, nsec = divmod(t_ns, _NS_PER_S)
            rec = _CLOCK_REC.pack(_OP_MESSAGE, 34, cid, 0, t_ns, t_ns, _CDR_LE, sec, nsec)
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
            head = _MSG_HEAD.pack(_OP_MESSAGE, _MSG_OVERHEAD + len(data), cid, 0, t_ns, t_ns)
        except struct.error as err:
            raise _bad_write(topic, t_ns, err) from err
        self._append(cid, t_ns, head + data)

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


def _bag_dir(path: str | os.PathLike[str]) -> Path:
    """The rosbag2 directory of ``path`` (the directory or its .mcap file), checked."""
    bagdir = Path(path)
    if bagdir.suffix == '.mcap' and bagdir.is_file():
        bagdir = bagdir.parent
    if not bagdir.exists():
        raise BagError(f'bag {bagdir} does not exist')
    if not bagdir.is_dir():
        raise BagError(f'{bagdir} is not a rosbag2 bag (expected a directory)')
    if not (bagdir / 'metadata.yaml').is_file():
        if any(bagdir.glob('*.mcap')):
            raise BagError(
                f'bag {bagdir} has no metadata.yaml: its writer did not finish (killed?). '
                f'hydrobench.io.recover_bag({str(bagdir)!r}) rebuilds it from its chunks.'
            )
        raise BagError(f'{bagdir} is not a rosbag2 bag: no metadata.yaml')
    return bagdir


def _open_reader(bagdir: Path) -> AnyReader:
    """An open AnyReader on ``bagdir``; failures become BagError."""
    try:
        reader = AnyReader([bagdir], default_typestore=TYPESTORE)
        reader.open()
    except _READ_ERRORS as err:
        raise BagError(f'cannot open bag {bagdir}: {err}') from err
    return reader


def read_bag(
    path: str | os.PathLike[str], topics: Sequence[str] | None = None
) -> Iterator[tuple[str, str, int, Any]]:
    """Stream ``(topic, msgtype, t_ns, msg)`` in log-time order, optionally only ``topics``.

    The bag is opened (and checked) at the call, read lazily while iterating, and closed
    when the iterator is exhausted or closed. ``msg`` is a rosbags message object.
    """
    bagdir = _bag_dir(path)
    reader = _open_reader(bagdir)
    return _iter_messages(reader, bagdir, None if topics is None else set(topics))


def _iter_messages(
    reader: AnyReader, bagdir: Path, topics: set[str] | None
) -> Iterator[tuple[str, str, int, Any]]:
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        if not conns:
            return
        for conn, t_ns, raw in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, t_ns, reader.deserialize(raw, conn.msgtype)
    except _READ_ERRORS as err:
        raise BagError(f'bag {bagdir} is corrupt: {err}') from err
    finally:
        reader.close()


_JOINT_FIELDS = ('position', 'velocity', 'effort')


def _series_getter(msgtype: str, field: str | None, index: int) -> Callable[[Any], float]:
    """Function picking the scalar ``field`` out of a message of ``msgtype``."""
    if msgtype == FLOAT64 and field in (None, 'data'):
        return lambda msg: msg.data
    if msgtype == FLUID_PRESSURE and field in (None, 'fluid_pressure'):
        return lambda msg: msg.fluid_pressure
    if msgtype == JOINT_STATE and field in _JOINT_FIELDS:

        def joint(msg: Any) -> float:
            values = getattr(msg, field)
            return float(values[index]) if len(values) > index else np.nan

        return joint
    choices = {FLOAT64: "None or 'data'", FLUID_PRESSURE: "None or 'fluid_pressure'"}.get(
        msgtype, ', '.join(repr(f) for f in _JOINT_FIELDS) if msgtype == JOINT_STATE else 'none'
    )
    raise ValueError(f'no series {field!r} in {msgtype}; fields: {choices}')


def read_series(
    path: str | os.PathLike[str], topic: str, field: str | None = None, *, index: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Log times (s, float64) and values of one scalar of ``topic``, in log-time order.

    Float64 gives ``.data``, FluidPressure ``.fluid_pressure`` (Pa); JointState needs
    ``field`` 'position', 'velocity' or 'effort' and takes joint ``index`` (NaN if absent).
    """
    return read_series_many(path, [(topic, field)], index=index)[(topic, field)]


def read_series_many(
    path: str | os.PathLike[str],
    requests: Sequence[tuple[str, str | None]],
    *,
    index: int = 0,
) -> dict[tuple[str, str | None], tuple[np.ndarray, np.ndarray]]:
    """``read_series`` for several (topic, field) pairs in one pass over the bag.

    rosbags parses every chunk whatever the topic filter, so one pass for all plotted
    series costs about as much as one ``read_series``.
    """
    requests = list(dict.fromkeys(requests))
    bagdir = _bag_dir(path)
    reader = _open_reader(bagdir)
    try:
        by_topic: dict[str, list[tuple[str, str | None]]] = {}
        for topic, field in requests:
            by_topic.setdefault(topic, []).append((topic, field))
        conns = [c for c in reader.connections if c.topic in by_topic]
        missing = set(by_topic) - {c.topic for c in conns}
        if missing:
            have = ', '.join(sorted({c.topic for c in reader.connections})) or 'none'
            raise BagError(
                f'topic {", ".join(sorted(missing))} not in bag {bagdir} (topics: {have})'
            )
        msgtypes = {c.topic: c.msgtype for c in conns}
        getters = {
            topic: [(key, _series_getter(msgtypes[topic], key[1], index)) for key in keys]
            for topic, keys in by_topic.items()
        }
        times: dict[tuple[str, str | None], list[int]] = {key: [] for key in requests}
        values: dict[tuple[str, str | None], list[float]] = {key: [] for key in requests}
        try:
            for conn, t_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                for key, getter in getters[conn.topic]:
                    times[key].append(t_ns)
                    values[key].append(getter(msg))
        except _READ_ERRORS as err:
            raise BagError(f'bag {bagdir} is corrupt: {err}') from err
    finally:
        reader.close()
    return {
        key: (np.asarray(times[key], np.int64) / 1e9, np.asarray(values[key], np.float64))
        for key in times
    }


class _TruncatedError(Exception):
    """The MCAP data ends inside a record: stop there."""


def _unpack(fmt: str, buf: memoryview, pos: int) -> tuple[tuple[Any, ...], int]:
    """Unpack ``fmt`` at ``pos``; return the values and the position after them."""
    end = pos + struct.calcsize(fmt)
    if end > len(buf):
        raise _TruncatedError
    return struct.unpack_from(fmt, buf, pos), end


def _take(buf: memoryview, pos: int, size: int) -> tuple[memoryview, int]:
    """The ``size`` bytes at ``pos`` and the position after them."""
    end = pos + size
    if end > len(buf):
        raise _TruncatedError
    return buf[pos:end], end


def _take_str(buf: memoryview, pos: int) -> tuple[str, int]:
    """An MCAP string (uint32 length, UTF-8) at ``pos`` and the position after it."""
    (size,), pos = _unpack('<I', buf, pos)
    raw, pos = _take(buf, pos, size)
    return bytes(raw).decode(), pos


def _iter_records(buf: memoryview) -> Iterator[tuple[int, memoryview]]:
    """Complete (opcode, body) records of ``buf``; stops silently at a truncated one."""
    pos = 0
    while pos + 9 <= len(buf):
        op, size = struct.unpack_from('<BQ', buf, pos)
        if pos + 9 + size > len(buf):
            return
        yield op, buf[pos + 9 : pos + 9 + size]
        pos += 9 + size


def _chunk_records(body: memoryview) -> list[tuple[int, memoryview]]:
    """The records inside one chunk body, decompressed and CRC-checked; _TruncatedError if bad."""
    (_, _, usize, crc), pos = _unpack('<QQQI', body, 0)
    compression, pos = _take_str(body, pos)
    (csize,), pos = _unpack('<Q', body, pos)
    data, _ = _take(body, pos, csize)
    try:
        if compression == 'zstd':
            records = memoryview(zstd.decompress(data))
        elif compression == 'lz4':
            records = memoryview(lz4_decompress(bytes(data)))
        elif compression == '':
            records = data
        else:
            raise BagError(f'unsupported MCAP chunk compression {compression!r}')
    except (zstd.ZstdError, RuntimeError) as err:
        raise _TruncatedError from err
    if len(records) != usize or (crc and zlib.crc32(records) != crc):
        raise _TruncatedError
    inner = list(_iter_records(records))
    if sum(9 + len(b) for _, b in inner) != usize:
        raise _TruncatedError
    return inner


def _scan_mcap(fobj: BinaryIO) -> Iterator[tuple[int, memoryview]]:
    """Schema, channel and message records of an MCAP file, up to its first damaged record.

    Reads one top-level record at a time, so memory stays at about one chunk.
    """
    size = os.fstat(fobj.fileno()).st_size
    magic = fobj.read(8)
    if len(magic) < 8:
        return
    if magic != _MCAP_MAGIC:
        raise BagError('not an MCAP file (bad magic)')
    while True:
        head = fobj.read(9)
        if len(head) < 9:
            return
        op, length = struct.unpack('<BQ', head)
        if op in (_OP_DATA_END, _OP_FOOTER) or length > size - fobj.tell():
            return
        body = fobj.read(length)
        if op == _OP_CHUNK:
            try:
                records = _chunk_records(memoryview(body))
            except _TruncatedError:
                return
            yield from records
        elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE):
            yield op, memoryview(body)


@cache
def _schema_hash(msgtype: str, encoding: str, text: str) -> str:
    """RIHS01 hash of ``msgtype`` computed from an MCAP schema, as AnyReader checks it."""
    store = get_typestore(Stores.EMPTY)
    if encoding == 'ros2msg':
        store.register(get_types_from_msg(text, msgtype))
    elif encoding == 'ros2idl':
        sep = '=' * 80 + '\n'
        parts = text.split(sep)[1:] if text.startswith(sep) else [f'IDL: {msgtype}\n{text}']
        for part in parts:
            idl = part.split('\n', 1)[1]
            store.register(get_types_from_idl(idl))
    else:
        raise BagError(f'cannot recover {msgtype}: schema encoding {encoding!r}')
    return store.hash_rihs01(msgtype)


def _copy_mcap(src: BinaryIO, writer: _Rosbag2Writer) -> int:
    """Copy the readable messages of MCAP file ``src`` into ``writer``; return their number."""
    storage = writer.storage
    assert isinstance(storage, _McapStorage)
    schemas: dict[int, tuple[str, str, str]] = {}
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = {}
    new_ids: dict[int, int] = {}
    count = 0
    for op, body in _scan_mcap(src):
        try:
            if op == _OP_SCHEMA:
                (sid,), pos = _unpack('<H', body, 0)
                name, pos = _take_str(body, pos)
                encoding, pos = _take_str(body, pos)
                (size,), pos = _unpack('<I', body, pos)
                data, _ = _take(body, pos, size)
                schemas[sid] = (name, encoding, bytes(data).decode())
            elif op == _OP_CHANNEL:
                (cid, sid), pos = _unpack('<HH', body, 0)
                topic, pos = _take_str(body, pos)
                encoding, pos = _take_str(body, pos)
                (size,), pos = _unpack('<I', body, pos)
                meta_raw, _ = _take(body, pos, size)
                meta: dict[str, str] = {}
                mpos = 0
                while mpos < len(meta_raw):
                    key, mpos = _take_str(meta_raw, mpos)
                    meta[key], mpos = _take_str(meta_raw, mpos)
                channels[cid] = (sid, topic, encoding, meta)
            else:
                (cid, _, log_time, _), pos = _unpack('<HIQQ', body, 0)
                if cid not in new_ids:
                    new_ids[cid] = _recover_connection(writer, cid, schemas, channels)
                new = new_ids[cid]
                data = bytes(body[pos:])
                head = _MSG_HEAD.pack(
                    _OP_MESSAGE, _MSG_OVERHEAD + len(data), new, 0, log_time, log_time
                )
                storage.append(new, log_time, head + data)
                count += 1
        except (_TruncatedError, UnicodeDecodeError):
            break
    return count


def _recover_connection(
    writer: _Rosbag2Writer,
    cid: int,
    schemas: Mapping[int, tuple[str, str, str]],
    channels: Mapping[int, tuple[int, str, str, dict[str, str]]],
) -> int:
    """Register MCAP channel ``cid`` in ``writer``; return its new channel id."""
    if cid not in channels:
        raise BagError(f'message on channel {cid} before its channel record')
    sid, topic, encoding, meta = channels[cid]
    if sid not in schemas:
        raise BagError(f'cannot recover {topic}: it has no schema')
    msgtype, schema_encoding, text = schemas[sid]
    conn = writer.add_connection(
        topic,
        msgtype,
        msgdef=text,
        rihs01=_schema_hash(msgtype, schema_encoding, text),
        serialization_format=encoding,
        offered_qos_profiles=parse_qos(meta.get('offered_qos_profiles', '')),
    )
    return conn.id


def recover_bag(path: str | os.PathLike[str], output: str | os.PathLike[str] | None = None) -> int:
    """Rebuild a bag whose writer was killed from the chunks that reached its file.

    Writes a complete MCAP and metadata.yaml, in place (default) or as a new bag
    ``output``; messages of the chunk being filled at the kill are lost. A complete bag
    is left as it is. Returns the number of messages in the resulting bag.
    """
    bagdir = Path(path)
    if not bagdir.is_dir():
        raise BagError(f'bag {bagdir} does not exist')
    mcaps = sorted(bagdir.glob('*.mcap'))
    if len(mcaps) != 1:
        raise BagError(f'bag {bagdir} holds {len(mcaps)} .mcap files; can recover only one')
    src = mcaps[0]
    if output is None and (bagdir / 'metadata.yaml').is_file() and _has_footer(src):
        reader = _open_reader(bagdir)
        count = reader.message_count
        reader.close()
        return count

    target = Path(output) if output is not None else None
    tmp_root = bagdir.parent / f'.{bagdir.name}.recovering'
    dest = target if target is not None else tmp_root / bagdir.name
    if target is None:
        shutil.rmtree(tmp_root, ignore_errors=True)
    writer = _Rosbag2Writer(dest, DEFAULT_CHUNK_SIZE)
    try:
        writer.open()
        with src.open('rb') as fobj:
            count = _copy_mcap(fobj, writer)
        writer.close()
    except (WriterError, OSError, BagError, TypesysError) as err:
        writer.abort()
        raise BagError(f'cannot recover bag {bagdir}: {err}') from err
    if target is None:
        new_mcap = bagdir / f'{bagdir.name}.mcap'
        os.replace(dest / new_mcap.name, new_mcap)
        if src != new_mcap:
            src.unlink()
        os.replace(dest / 'metadata.yaml', bagdir / 'metadata.yaml')
        shutil.rmtree(tmp_root)
    return count


def _has_footer(mcap: Path) -> bool:
    """Whether ``mcap`` ends with a footer and the closing magic, as a finished file does."""
    with mcap.open('rb') as fobj:
        size = fobj.seek(0, os.SEEK_END)
        if size < 8 + 37:
            return False
        fobj.seek(size - 37)
        tail = fobj.read(37)
    return tail[:1] == bytes([_OP_FOOTER]) and tail[-8:] == _MCAP_MAGIC
