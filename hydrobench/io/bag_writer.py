"""Write bench bags: rosbag2 directories with MCAP storage, without rclpy.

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
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache, partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapWriter

from hydrobench.io.errors import BagError
from hydrobench.io.mcap_records import OP_MESSAGE
from hydrobench.io.topics import (
    CLOCK,
    CLOCK_TOPIC,
    FLOAT64,
    FLUID_PRESSURE,
    JOINT_STATE,
    OFFERED_QOS_PROFILES_YAML,
    TOPICS,
)
from hydrobench.io.typestore import TYPESTORE, msgdef

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.rosbag2.enums import CompressionMode


DEFAULT_CHUNK_SIZE = 1 << 20
"""Uncompressed MCAP chunk size after which a chunk is closed and flushed (bytes)."""


_BENCH_QOS = parse_qos(OFFERED_QOS_PROFILES_YAML)
_CDR_LE = b'\x00\x01\x00\x00'
_NS_PER_S = 1_000_000_000

# MCAP message record: opcode, record length, channel id, sequence, log time, publish time.
MSG_HEAD = struct.Struct('<BQHIQQ')
MSG_OVERHEAD = MSG_HEAD.size - 9
_FLOAT64_REC = struct.Struct('<BQHIQQ4sd')
_CLOCK_REC = struct.Struct('<BQHIQQ4siI')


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
        head = MSG_HEAD.pack(
            OP_MESSAGE, MSG_OVERHEAD + len(data), connection.id, 0, timestamp, timestamp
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
            rec = _FLOAT64_REC.pack(OP_MESSAGE, 34, cid, 0, t_ns, t_ns, _CDR_LE, value)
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
                OP_MESSAGE, length, cid, 0, t_ns, t_ns, _CDR_LE,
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
                OP_MESSAGE, rec.size - 9, cid, 0, t_ns, t_ns, _CDR_LE, sec, nsec, *middle,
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
            rec = _CLOCK_REC.pack(OP_MESSAGE, 34, cid, 0, t_ns, t_ns, _CDR_LE, sec, nsec)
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
