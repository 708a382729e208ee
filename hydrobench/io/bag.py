"""Bench bags (rosbag2 directories, MCAP storage), without rclpy: the public names.

``bag_writer``: ``BagWriter``; ``bag_reader``: ``read_bag``, ``read_series``,
``read_series_many``; ``bag_recover``: ``recover_bag``; ``typestore``: ``TYPESTORE``.
Each name loads its own module on first use (PEP 562), so that a writer does not import
the readers' rosbags typestores (0.25 s).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hydrobench.io.bag_reader import read_bag, read_series, read_series_many
    from hydrobench.io.bag_recover import recover_bag
    from hydrobench.io.bag_writer import DEFAULT_CHUNK_SIZE, BagWriter
    from hydrobench.io.typestore import TYPESTORE

MODULES = {
    'DEFAULT_CHUNK_SIZE': 'hydrobench.io.bag_writer',
    'TYPESTORE': 'hydrobench.io.typestore',
    'BagWriter': 'hydrobench.io.bag_writer',
    'read_bag': 'hydrobench.io.bag_reader',
    'read_series': 'hydrobench.io.bag_reader',
    'read_series_many': 'hydrobench.io.bag_reader',
    'recover_bag': 'hydrobench.io.bag_recover',
}
"""Public name -> the module that defines it."""

__all__ = [
    'DEFAULT_CHUNK_SIZE',
    'TYPESTORE',
    'BagWriter',
    'read_bag',
    'read_series',
    'read_series_many',
    'recover_bag',
]


def __getattr__(name: str) -> Any:
    """Import the module of ``name`` on first use (PEP 562)."""
    module = MODULES.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value
