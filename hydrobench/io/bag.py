"""Bench bags (rosbag2 directories, MCAP storage), without rclpy: the public names.

``bag_writer``: ``BagWriter``; ``bag_reader``: ``read_bag``, ``read_series``,
``read_series_many``; ``bag_recover``: ``recover_bag``; ``typestore``: ``TYPESTORE``.
"""

from __future__ import annotations

from hydrobench.io.bag_reader import read_bag, read_series, read_series_many
from hydrobench.io.bag_recover import recover_bag
from hydrobench.io.bag_writer import DEFAULT_CHUNK_SIZE, BagWriter
from hydrobench.io.typestore import TYPESTORE

__all__ = [
    'DEFAULT_CHUNK_SIZE',
    'TYPESTORE',
    'BagWriter',
    'read_bag',
    'read_series',
    'read_series_many',
    'recover_bag',
]
