"""Bench bags read back with rosbags: messages in log-time order, or scalar series."""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import ReaderError
from rosbags.serde import SerdeError
from rosbags.typesys import TypesysError

from hydrobench.io.errors import BagError
from hydrobench.io.topics import FLOAT64, FLUID_PRESSURE, JOINT_STATE
from hydrobench.io.typestore import TYPESTORE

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
    TypeError,
    AttributeError,
    OverflowError,
    EOFError,
    MemoryError,  # a damaged length field asking for more than there is
)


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
        for topic, msgtype in msgtypes.items():
            if msgtype not in (FLOAT64, FLUID_PRESSURE, JOINT_STATE):  # a damaged bag's too
                raise BagError(f'bag {bagdir}: topic {topic} holds {msgtype or "no type"}, '
                               'not a bench signal (Float64, FluidPressure, JointState)')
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
