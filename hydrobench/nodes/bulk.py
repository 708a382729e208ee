"""The plant's messages of several ticks in one: the recorder's bulk feed (BULK_TOPIC).

A tick's sensor topics and joint state are a dozen messages; read one subscription each,
they cost the recorder a callback each and the plant a publish each, and on a loaded
2-core machine a publish to another process costs 100-150 us (the reader is woken). With
the bulk feed the plant packs the CDR bytes it publishes, the same bytes, into one
std_msgs/UInt8MultiArray every BULK_TICKS ticks, and publishes a topic one by one only
while something else subscribes it (a controller the joint state and setpoint). In
lockstep the plant also forwards the setpoints it publishes and every command it receives,
as received, so the recorder subscribes neither.

Payload (the array's data): ``uint32`` mask of the slots the plant carries (bit i: slot i
of ``bulk_topics``; a tick is complete once each has delivered it), then groups: ``uint16``
record count, then per record ``uint8`` slot, ``uint32`` length and that many CDR bytes
(the message as on its own topic, encapsulation header included). A group holds one tick's
sensor messages and the commands received since the previous tick. Little endian.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator

from hydrobench.io import samples as S
from hydrobench.io import topics as T

BULK_TOPIC = '/bench/plant/bulk'
"""std_msgs/UInt8MultiArray: the plant's sensor topics and joint state of BULK_TICKS ticks."""
BULK_TICKS = 20
"""Ticks per bulk message (also sent at the run's end and when the plant waits for the
recorder, so flow control never waits on a tick held here)."""

_COUNT = struct.Struct('<H')
_RECORD = struct.Struct('<BI')
_HEADER = struct.Struct('<4sIII')
"""CDR of UInt8MultiArray up to its data: encapsulation, no dims, data_offset, length."""
_MASK = struct.Struct('<I')
_CDR_LE = b'\x00\x01\x00\x00'


def bulk_topics(actuator: str) -> list[str]:
    """The topics a bulk record's slot indexes: the plant's floats, pressures, joint state,
    then setpoint and valve command (lockstep)."""
    return [*(t for t, _ in S.FLOAT_FIELDS), *(t for t, _ in S.PRESSURE_FIELDS),
            S.joint_topic(actuator), T.SETPOINT.name, T.VALVE_COMMAND.name]


JOINT_SLOT = len(S.FLOAT_FIELDS) + len(S.PRESSURE_FIELDS)
SETPOINT_SLOT = JOINT_SLOT + 1
COMMAND_SLOT = JOINT_SLOT + 2
SENSOR_MASK = (1 << (JOINT_SLOT + 1)) - 1
"""Slots of every sensor topic and the joint state."""


class BulkBuffer:
    """The plant side: records added tick by tick, ``take()`` the message to publish."""

    def __init__(self, mask: int = SENSOR_MASK) -> None:
        self.mask = mask
        self.parts: list[bytes] = []
        self.ticks = 0
        self._tick: list[bytes] = []
        self._records = 0

    def add(self, slot: int, cdr: bytes) -> None:
        """One message of the current tick."""
        self._tick.append(_RECORD.pack(slot, len(cdr)))
        self._tick.append(cdr)
        self._records += 1
        if self._records >= 60_000:  # the uint16 count of a group
            self.end_tick()

    def add_block(self, count: int, block: bytes) -> None:
        """``count`` messages of the current tick already packed as records (``record_block``
        lays them out): one join instead of a record each."""
        if self._records + count > 60_000:
            self.end_tick()
        self._tick.append(block)
        self._records += count

    def end_tick(self) -> bool:
        """Close the current tick; True once BULK_TICKS ticks are held."""
        if self._tick:
            self.parts.append(_COUNT.pack(self._records))
            self.parts.extend(self._tick)
            self._tick = []
            self._records = 0
            self.ticks += 1
        return self.ticks >= BULK_TICKS

    def take(self) -> bytes | None:
        """The CDR of the UInt8MultiArray holding every record so far (None if none),
        emptied."""
        self.end_tick()
        if not self.ticks:
            return None
        data = b''.join(self.parts)
        self.parts = []
        self.ticks = 0
        return _HEADER.pack(_CDR_LE, 0, 0, 4 + len(data)) + _MASK.pack(self.mask) + data


def record_block(layouts: list[tuple[int, struct.Struct]]) -> struct.Struct:
    """One struct packing a record of each (slot, CDR layout) in turn: its slot, its length
    and its fields (the layouts little endian: ``<`` and no alignment between them)."""
    fmt = ''.join(f'{_RECORD.format[1:]}{layout.format.lstrip("<")}' for _, layout in layouts)
    return struct.Struct('<' + fmt)


def mask(raw: bytes) -> int:
    """The slots a bulk message's plant carries (0 if ``raw`` is not a bulk message)."""
    if len(raw) < _HEADER.size + _MASK.size or raw[1] != 1:
        return 0
    return _MASK.unpack_from(raw, _HEADER.size)[0]


def unpack(raw: bytes) -> Iterator[list[tuple[int, bytes]]]:
    """The groups of a bulk message, each a list of (slot, CDR bytes) in publishing order."""
    if len(raw) < _HEADER.size + _MASK.size or raw[1] != 1:
        return
    _, dims, _, length = _HEADER.unpack_from(raw, 0)
    if dims:
        return
    raw = bytes(raw)  # (a no-op for the bytes of a raw subscription) slices are then bytes
    count_at, record_at, head = _COUNT.unpack_from, _RECORD.unpack_from, _RECORD.size
    pos, end = _HEADER.size + _MASK.size, min(len(raw), _HEADER.size + length)
    while pos + _COUNT.size <= end:
        (count,), pos = count_at(raw, pos), pos + _COUNT.size
        records = []
        append = records.append
        for _ in range(count):
            slot, size = record_at(raw, pos)
            pos += head
            append((slot, raw[pos:pos + size]))
            pos += size
        yield records
