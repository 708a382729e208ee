"""A minimal Foxglove WebSocket protocol client (subprotocol ``foxglove.sdk.v1``).

Written from the protocol spec, independent of the server it tests: it takes the
``advertise`` ops, subscribes the topics it is asked for and collects Message Data frames
(opcode 1: uint32 subscription id, uint64 timestamp ns, payload; little endian) until the
server closes the connection or the time is up. Used by the live-view test and by
benchmarks/bench_realtime.py --foxglove.
"""

from __future__ import annotations

import json
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 1
TIME = 2
_HEADER = struct.Struct('<BIQ')


@dataclass
class Received:
    """What one client saw: advertised channels by topic, messages by topic, server times."""

    channels: dict[str, dict] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    times: list[int] = field(default_factory=list)
    subprotocol: str | None = None
    server_info: dict = field(default_factory=dict)


def connect_retrying(url: str, timeout: float) -> Any:
    """Open ``url`` with the Foxglove subprotocol, retrying while the server is not up yet."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=5, max_size=None)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def collect(url: str, topics: Iterable[str] | None = None, timeout: float = 60.0,
            connect_timeout: float = 30.0) -> Received:
    """Subscribe ``topics`` (None: every advertised one) and collect until closed/timeout."""
    wanted = None if topics is None else list(topics)
    got = Received()
    with connect_retrying(url, connect_timeout) as ws:
        got.subprotocol = ws.subprotocol
        _receive(ws, wanted, got, time.monotonic() + timeout)
    return got


def _receive(ws: Any, wanted: list[str] | None, got: Received, deadline: float) -> None:
    """Answer ``advertise`` with a subscription and keep the data frames, until ``deadline``."""
    by_sub: dict[int, str] = {}
    try:
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=max(0.0, deadline - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op['op'] == 'serverInfo':
                    got.server_info = op
                elif op['op'] == 'advertise':
                    subs = []
                    for chan in op['channels']:
                        got.channels[chan['topic']] = chan
                        if wanted is None or chan['topic'] in wanted:
                            sub_id = len(by_sub) + 1
                            by_sub[sub_id] = chan['topic']
                            subs.append((chan['topic'], sub_id, chan['id']))
                    if wanted is not None:  # subscribe in the order asked for
                        subs.sort(key=lambda s: wanted.index(s[0]))
                    if subs:
                        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                            {'id': sub_id, 'channelId': cid} for _, sub_id, cid in subs]}))
                continue
            if frame[0] == MESSAGE_DATA:
                _, sub_id, stamp = _HEADER.unpack_from(frame)
                topic = by_sub[sub_id]
                got.messages.setdefault(topic, []).append((stamp, bytes(frame[_HEADER.size:])))
            elif frame[0] == TIME:
                got.times.append(struct.unpack_from('<Q', frame, 1)[0])
    except ConnectionClosed:
        pass
