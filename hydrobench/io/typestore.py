"""Message definitions: the bench's ROS 2 typestore and typestores built from MCAP schemas."""

from __future__ import annotations

from functools import cache
from typing import Any

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
"""Message definitions of ROS 2 Kilted, the distribution of the rclpy 9 wheels we run."""

_IDL_SEP = '=' * 80 + '\n'


@cache
def msgdef(msgtype: str) -> tuple[str, str]:
    """Message definition text and RIHS01 hash of a Kilted type."""
    return TYPESTORE.generate_msgdef(msgtype, ros_version=2)[0], TYPESTORE.hash_rihs01(msgtype)


def schema_store(msgtype: str, encoding: str, text: str) -> Any:
    """A typestore holding ``msgtype`` as an MCAP schema ('ros2msg' or 'ros2idl') defines it.

    ValueError for another schema encoding.
    """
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
