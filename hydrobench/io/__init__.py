"""Bag I/O of the bench: topic contract, MCAP rosbag2 writer and readers. No rclpy here.

``hydrobench.io.topics`` is plain data; the bag functions load on first use, each from its
own module (the readers pull in rosbags' typestores, ~0.25 s to import), so ROS nodes that
only need topic names, and a run that only writes, stay quick to start.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hydrobench.io.errors import BagError
from hydrobench.io.topics import TOPICS, Topic

if TYPE_CHECKING:
    from hydrobench.io.bag import (
        DEFAULT_CHUNK_SIZE,
        BagWriter,
        read_bag,
        read_series,
        read_series_many,
        recover_bag,
    )

_BAG_NAMES = frozenset(
    {
        'DEFAULT_CHUNK_SIZE',
        'BagWriter',
        'read_bag',
        'read_series',
        'read_series_many',
        'recover_bag',
    }
)

__all__ = [
    'DEFAULT_CHUNK_SIZE',
    'TOPICS',
    'BagError',
    'BagWriter',
    'Topic',
    'read_bag',
    'read_series',
    'read_series_many',
    'recover_bag',
]


def __getattr__(name: str) -> Any:
    """Load the bag functions lazily (PEP 562)."""
    if name in _BAG_NAMES:
        from hydrobench.io import bag

        value = getattr(bag, name)
        globals()[name] = value
        return value
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
