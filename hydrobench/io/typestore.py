"""Message definitions: the bench's ROS 2 typestore and typestores built from MCAP schemas.

:data:`TYPESTORE` (rosbags' Kilted store) loads on first use: importing it builds every
distribution's store before Kilted's (~0.25 s). A writer needs of it only the definition
text and RIHS01 hash of a few types, which :func:`msgdef` keeps in a small JSON file below
the cache directory (``~/.cache/hydrobench``, see :mod:`hydrobench.model.cache`), named
after the store and the rosbags version, so that writing a bag does not load the store.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from functools import cache
from typing import Any

from hydrobench.io.topics import TOPICS
from hydrobench.model.cache import cache_root

STORE = 'ROS2_KILTED'
"""The rosbags store of ROS 2 Kilted, the distribution of the rclpy 9 wheels we run."""

_IDL_SEP = '=' * 80 + '\n'


@cache
def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores[STORE])


def __getattr__(name: str) -> Any:
    """``TYPESTORE``: the message definitions of ROS 2 Kilted, built on first use (PEP 562)."""
    if name == 'TYPESTORE':
        return _store()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def _cache_file() -> str:
    from importlib.metadata import version

    return str(cache_root() / f'msgdefs-{STORE.lower()}-rosbags-{version("rosbags")}.json')


@cache
def _cached() -> dict[str, list[str]]:
    """The definitions kept on disk: msgtype -> [text, RIHS01] (empty if none or unreadable)."""
    try:
        with open(_cache_file(), encoding='utf-8') as file:
            data = json.load(file)
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {k: v for k, v in data.items()
            if isinstance(v, list) and len(v) == 2 and all(isinstance(s, str) for s in v)}


def _keep(msgtypes: set[str]) -> None:
    """Add the definitions of ``msgtypes`` (known types) from the store to the file (written
    whole, then renamed); silent if not writable."""
    store = _store()
    kept = _cached()
    for msgtype in msgtypes:
        kept[msgtype] = [store.generate_msgdef(msgtype, ros_version=2)[0],
                         store.hash_rihs01(msgtype)]
    path = _cache_file()
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix='.tmp')
    except OSError:
        return
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as file:
            json.dump(kept, file, sort_keys=True)
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def is_known(msgtype: str) -> bool:
    """Whether ``msgtype`` is a Kilted message type."""
    return msgtype in _cached() or msgtype in _store().fielddefs


def msgdef(msgtype: str) -> tuple[str, str]:
    """Message definition text and RIHS01 hash of a Kilted type (KeyError if unknown).

    The first type missing from the file brings every type of the bench's topics in with
    it, so that the store is built once, not once per type.
    """
    kept = _cached().get(msgtype)
    if kept is None:
        if msgtype not in _store().fielddefs:
            raise KeyError(msgtype)
        _keep({msgtype, *(topic.msgtype for topic in TOPICS.values())})
        kept = _cached()[msgtype]
    return kept[0], kept[1]


def schema_store(msgtype: str, encoding: str, text: str) -> Any:
    """A typestore holding ``msgtype`` as an MCAP schema ('ros2msg' or 'ros2idl') defines it.

    ValueError for another schema encoding.
    """
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    if encoding == 'ros2msg':
        store.register(get_types_from_msg(text, msgtype))
    elif encoding == 'ros2idl':
        parts = (text.split(_IDL_SEP)[1:] if text.startswith(_IDL_SEP)
                 else [f'IDL: {msgtype}\n{text}'])
        for part in parts:
            store.register(get_types_from_idl(part.split('\n', 1)[1]))
    else:
        raise ValueError(f'schema encoding {encoding!r}')
    return store
