"""MCAP message records of the bench's message types, one at a time or a block at once.

A record is the MCAP message head (opcode, length, channel, sequence 0, log and publish
time) followed by the CDR message (little-endian, 4-byte encapsulation header), byte for
byte what rosbags' serialiser gives (the tests compare them). ``struct`` packs one record;
``pack_rows`` lays out many with numpy: a template record per topic, tiled, with the log
times, header stamps and values written into their columns.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hydrobench.io.mcap_records import OP_MESSAGE
from hydrobench.io.topics import FLOAT64, FLUID_PRESSURE, JOINT_STATE

CDR_LE = b'\x00\x01\x00\x00'
"""CDR encapsulation header: little-endian plain CDR."""
NS = 1_000_000_000

FLOAT64_REC = struct.Struct('<BQHIQQ4sd')
CLOCK_REC = struct.Struct('<BQHIQQ4siI')
_LOG_AT, _PUB_AT, _SEC_AT, _NSEC_AT = 15, 23, 35, 39
"""Record offsets of the log and publish times and of a header stamp's sec and nanosec."""
_MAX_STAMP_NS = (2**31 - 1) * NS + NS - 1
"""The latest time a builtin_interfaces/Time (int32 sec) holds."""


@lru_cache(maxsize=256)
def fluid_pressure_struct(frame_id: str) -> tuple[struct.Struct, bytes, int]:
    """Record layout of a FluidPressure with this frame_id: struct, frame bytes, length."""
    frame = frame_id.encode() + b'\x00'
    pad = -(12 + len(frame)) % 8
    rec = struct.Struct(f'<BQHIQQ4siII{len(frame)}s{pad}xdd')
    return rec, frame, rec.size - 9


def floats(x: float | Sequence[float] | np.ndarray) -> tuple[float, ...]:
    """Joint values as a flat tuple; a scalar is one joint."""
    if isinstance(x, float | int):
        return (x,)
    if np.ndim(x) == 0:
        return (float(x),)  # type: ignore[arg-type]
    if np.ndim(x) > 1:
        raise ValueError('expected a scalar or a 1-D sequence')
    return tuple(np.asarray(x, dtype=np.float64).tolist())


@lru_cache(maxsize=256)
def joint_state_layout(
    frame_id: str, names: tuple[str, ...], counts: tuple[int, int, int]
) -> tuple[struct.Struct, tuple[object, ...], tuple[int, int, int]]:
    """Record layout of a JointState: struct, the packed values between stamp and arrays,
    and the record offset of each array's data (position, velocity, effort).

    CDR aligns each primitive to its size, counted from the end of the encapsulation header.
    """
    fmt = ['<BQHIQQ4siI']
    pos = 8
    middle: list[object] = []
    data_at: list[int] = []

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
        data_at.append(struct.calcsize(''.join(fmt)))
        if count:
            fmt.append(f'{count}d')
            pos += 8 * count
    return struct.Struct(''.join(fmt)), tuple(middle), (data_at[0], data_at[1], data_at[2])


@dataclass(frozen=True)
class Column:
    """Messages of one topic for a block: their log times (ns) and values, SI.

    ``values``: one array of length ``len(t_ns)`` for Float64 (``data``) and FluidPressure
    (``fluid_pressure``, absolute Pa; variance 0); for JointState (position, velocity,
    effort), each of shape ``(len(t_ns), len(names))`` or None for an empty array. Header
    stamps equal the log times.
    """

    topic: str
    msgtype: str
    t_ns: np.ndarray
    values: tuple[np.ndarray | None, ...]
    names: tuple[str, ...] = ()
    frame_id: str = ''

    @classmethod
    def float64(cls, topic: str, t_ns: np.ndarray, data: np.ndarray) -> Column:
        """std_msgs/Float64 messages."""
        return cls(topic, FLOAT64, t_ns, (data,))

    @classmethod
    def fluid_pressure(cls, topic: str, t_ns: np.ndarray, pressure_pa: np.ndarray,
                       frame_id: str = '') -> Column:
        """sensor_msgs/FluidPressure messages (absolute Pa)."""
        return cls(topic, FLUID_PRESSURE, t_ns, (pressure_pa,), frame_id=frame_id)

    @classmethod
    def joint_state(cls, topic: str, t_ns: np.ndarray, names: Sequence[str],
                    position: np.ndarray | None, velocity: np.ndarray | None,
                    effort: np.ndarray | None, frame_id: str = '') -> Column:
        """sensor_msgs/JointState messages; 1-D arrays are taken as one joint."""
        return cls(topic, JOINT_STATE, t_ns, (position, velocity, effort), tuple(names),
                   frame_id)


def _template(column: Column, cid: int) -> tuple[bytes, list[tuple[str, str, int]]]:
    """One record of ``column``'s layout with zero times and values, and the (name, dtype,
    offset) of the fields to fill in."""
    ids = (cid, 0, 0, 0, CDR_LE)
    if column.msgtype == FLOAT64:
        rec = FLOAT64_REC
        raw = rec.pack(OP_MESSAGE, rec.size - 9, *ids, 0.0)
        return raw, [('v0', '<f8', rec.size - 8)]
    stamp = [('sec', '<i4', _SEC_AT), ('nsec', '<u4', _NSEC_AT)]
    if column.msgtype == FLUID_PRESSURE:
        rec, frame, length = fluid_pressure_struct(column.frame_id)
        raw = rec.pack(OP_MESSAGE, length, *ids, 0, 0, len(frame), frame, 0.0, 0.0)
        return raw, [*stamp, ('v0', '<f8', rec.size - 16)]
    counts = tuple(0 if v is None else v.shape[1] for v in column.values)
    rec, middle, data_at = joint_state_layout(column.frame_id, column.names, counts)
    values = [0.0] * sum(counts)
    raw = rec.pack(OP_MESSAGE, rec.size - 9, *ids, 0, 0, *middle,
                   counts[0], *values[:counts[0]], counts[1],
                   *values[counts[0]:counts[0] + counts[1]], counts[2],
                   *values[counts[0] + counts[1]:])
    fields = [(f'v{k}', f'({n},)<f8', at) for k, (n, at) in enumerate(
        zip(counts, data_at, strict=True)) if n]
    return raw, [*stamp, *fields]


def normalised(column: Column) -> Column:
    """``column`` with int64 times and float64 values of the right shapes; ValueError if
    they do not fit the message type."""
    t_ns = np.asarray(column.t_ns)
    if t_ns.ndim != 1 or (t_ns.dtype.kind not in 'iu' and len(t_ns)):
        raise ValueError(f'{column.topic}: t_ns must be a 1-D array of integer ns')
    t_ns = t_ns.astype(np.int64, copy=False)
    n = len(t_ns)
    values: list[np.ndarray | None] = []
    for v in column.values:
        if v is None:
            values.append(None)
            continue
        try:
            arr = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f'{column.topic}: values must be numbers: {err}') from err
        if column.msgtype == JOINT_STATE and arr.ndim == 1:
            arr = arr.reshape(-1, 1)
        want = (n, len(column.names)) if column.msgtype == JOINT_STATE else (n,)
        if arr.shape != want:
            raise ValueError(f'{column.topic}: values of shape {arr.shape}, expected {want}')
        values.append(arr)
    if column.msgtype not in (FLOAT64, FLUID_PRESSURE, JOINT_STATE):
        raise ValueError(f'{column.topic}: no block layout for {column.msgtype}')
    if len(values) != (3 if column.msgtype == JOINT_STATE else 1):
        raise ValueError(f'{column.topic}: wrong number of value arrays for {column.msgtype}')
    if n and (int(t_ns.min()) < 0 or int(t_ns.max()) > _MAX_STAMP_NS):
        bad = int(t_ns[(t_ns < 0) | (t_ns > _MAX_STAMP_NS)][0])
        raise ValueError(f'cannot write {column.topic!r} at t_ns={bad}: out of range')
    return Column(column.topic, column.msgtype, t_ns, tuple(values), column.names,
                  column.frame_id)


def pack_rows(columns: Sequence[Column], cids: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """The records of normalised ``columns`` sharing their times, on channels ``cids``:
    uint8 rows of one instant each (the columns' records end to end, in column order),
    and the end offset of each record within a row."""
    t_ns = columns[0].t_ns
    n = len(t_ns)
    raws: list[bytes] = []
    names: list[str] = []
    formats: list[str] = []
    offsets: list[int] = []
    fills: list[tuple[str, np.ndarray]] = []
    stamped = False
    at = 0
    for k, (column, cid) in enumerate(zip(columns, cids, strict=True)):
        raw, fields = _template(column, cid)
        stamped |= column.msgtype != FLOAT64
        present = iter(v for v in column.values if v is not None)
        for name, fmt, offset in [('log', '<u8', _LOG_AT), ('pub', '<u8', _PUB_AT), *fields]:
            names.append(f'{name}{k}')
            formats.append(fmt)
            offsets.append(at + offset)
            if name.startswith('v'):
                fills.append((f'{name}{k}', next(present)))
        raws.append(raw)
        at += len(raw)
    rows = np.empty((n, at), dtype=np.uint8)
    rows[:] = np.frombuffer(b''.join(raws), dtype=np.uint8)
    view = rows.view(np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                               'itemsize': at})).reshape(n)
    sec, nsec = np.divmod(t_ns, NS) if stamped else (None, None)
    for name in names:
        if name.startswith(('log', 'pub')):
            view[name] = t_ns
        elif name.startswith('nsec'):
            view[name] = nsec
        elif name.startswith('sec'):
            view[name] = sec
    for name, values in fills:
        view[name] = values
    return rows, np.cumsum([len(r) for r in raws])
