"""Live view of the plant over the Foxglove WebSocket protocol (``foxglove-sdk``).

The plant hosts the server in its own process (``foxglove_port`` parameter, 0: off) and
hands it, each tick, the state it has just published on ROS: channels carry the bench's
topics with their ROS 2 schemas (``ros2msg`` definitions, ``cdr`` messages, the bytes the
topics carry: SI, pressures absolute Pa), each message timestamped with its tick's stamp
(sim time in lockstep, ROS time in real time), unstamped Float64 topics included. The
server runs on the SDK's own (Rust) threads; a channel nobody subscribes costs one list
walk per tick, a subscribed one a ``struct.pack`` and a hand-over to the SDK's queue
(``message_backlog_size``: a slow client loses the oldest messages, the plant never waits).

Why in the plant and not in a separate node that subscribes the topics: a forwarder would
add one more DDS reader to every plant publisher (a delivery per message in the tick
thread) and could only guess the stamp of the unstamped topics (spool, flows, command);
in the plant the stamp is known and the cost is measured in benchmarks/bench_realtime.py
(``--foxglove``, docs/live_view.md).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.io.bag import TYPESTORE
from hydrobench.nodes import common as C

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
TIME_EVERY = 10
"""Lockstep: the server's time (the app's playback cursor) is sent every this many ticks."""


def _schema(msgtype: str) -> Any:
    """The ``ros2msg`` schema of ``msgtype`` (its definition with dependencies, as in MCAP)."""
    from foxglove import Schema

    text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    return Schema(name=msgtype, encoding='ros2msg', data=text.encode())


class _Listener:
    """Counts the subscriptions of each channel and calls ``changed`` when they change."""

    def __init__(self, changed: Callable[[], None]) -> None:
        self.lock = threading.Lock()
        self.subs: dict[int, set[int]] = {}
        self.changed = changed

    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed ``channel``."""
        with self.lock:
            self.subs.setdefault(channel.id, set()).add(client.id)
        self.changed()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """A client unsubscribed ``channel`` (or left)."""
        with self.lock:
            self.subs.get(channel.id, set()).discard(client.id)
        self.changed()

    def subscribed(self) -> set[int]:
        """Ids of the channels at least one client subscribes."""
        with self.lock:
            return {cid for cid, clients in self.subs.items() if clients}


class LiveView:
    """A Foxglove WebSocket server carrying the plant's topics (see the module docstring).

    ``tick(sample, t_ns)`` logs a tick's state, ``command(raw, t_ns)`` a received command's
    CDR bytes, ``diagnostics(msg)`` a DiagnosticArray. With ``wait``, ``ready()`` is False
    until a client subscribes the joint state (the plant's ``foxglove_wait``).
    """

    def __init__(self, actuator: str, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 lockstep: bool = False, wait: bool = False) -> None:
        import foxglove
        from foxglove import Channel, Context
        from foxglove.websocket import Capability

        self.context = Context()

        def channel(topic: str, msgtype: str) -> Any:
            return Channel(topic, schema=_schema(msgtype), message_encoding='cdr',
                           context=self.context)

        self.floats = [(channel(topic, T.FLOAT64), field) for topic, field in S.FLOAT_FIELDS]
        self.pressures = [(channel(topic, T.FLUID_PRESSURE), field)
                          for topic, field in S.PRESSURE_FIELDS]
        self.joint = channel(S.joint_topic(actuator), T.JOINT_STATE)
        self.joint_name = S.JOINT_NAMES[actuator].encode() + b'\x00'
        self.joint_struct = C.joint_state_cdr(S.JOINT_NAMES[actuator])
        self.command_channel = channel(T.VALVE_COMMAND.name, T.FLOAT64)
        self.diag_channel = channel(T.DIAGNOSTICS.name, T.DIAGNOSTIC_ARRAY)
        self.clock = channel(T.CLOCK_TOPIC.name, T.CLOCK) if lockstep else None
        self.lockstep = lockstep
        self.wait = wait
        self.active_floats: list[tuple[Any, str]] = []
        self.active_pressures: list[tuple[Any, str]] = []
        self.joint_on = self.command_on = self.diag_on = self.clock_on = False
        self.listener = _Listener(self._refresh)
        self.server = foxglove.start_server(
            name='hydrobench', host=host, port=port, context=self.context,
            capabilities=[Capability.Time] if lockstep else [],
            server_listener=self.listener)
        self._until_time = 0

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.port)

    def _refresh(self) -> None:
        """Recompute which channels are logged (called from the SDK's thread)."""
        on = self.listener.subscribed()
        self.active_floats = [(c, f) for c, f in self.floats if c.id() in on]
        self.active_pressures = [(c, f) for c, f in self.pressures if c.id() in on]
        self.command_on = self.command_channel.id() in on
        self.diag_on = self.diag_channel.id() in on
        self.clock_on = self.clock is not None and self.clock.id() in on
        self.joint_on = self.joint.id() in on

    def ready(self) -> bool:
        """False while ``wait`` and no client subscribes the joint state."""
        return self.joint_on or not self.wait

    def tick(self, sample: Any, t_ns: int) -> None:
        """Log the state of one tick, stamped ``t_ns`` (lockstep: and /clock, server time)."""
        if self.lockstep:
            if self.clock_on:
                self.clock.log(C.clock_cdr(t_ns), log_time=t_ns)
            self._until_time -= 1
            if self._until_time <= 0:
                self._until_time = TIME_EVERY
                self.server.broadcast_time(t_ns)
        pack = C.FLOAT64_CDR.pack
        for chan, field in self.active_floats:
            chan.log(pack(C.CDR_LE, getattr(sample, field)), log_time=t_ns)
        if self.active_pressures:
            sec, nsec = divmod(t_ns, C.NS)
            pack = C.FLUID_PRESSURE_CDR.pack
            for chan, field in self.active_pressures:
                chan.log(pack(C.CDR_LE, sec, nsec, 1, b'', getattr(sample, field), 0.0),
                         log_time=t_ns)
        if self.joint_on:
            sec, nsec = divmod(t_ns, C.NS)
            self.joint.log(self.joint_struct.pack(
                C.CDR_LE, sec, nsec, 1, b'', 1, len(self.joint_name), self.joint_name,
                1, sample.position, 1, sample.velocity, 1, sample.effort), log_time=t_ns)

    def command(self, raw: bytes, t_ns: int) -> None:
        """Log a received valve command (its CDR bytes) at ``t_ns``."""
        if self.command_on:
            self.command_channel.log(bytes(raw), log_time=t_ns)

    def diagnostics(self, msg: Any, t_ns: int) -> None:
        """Log a DiagnosticArray at ``t_ns``."""
        if self.diag_on:
            from rclpy.serialization import serialize_message

            self.diag_channel.log(serialize_message(msg), log_time=t_ns)

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        self.server.stop()


def declare_live_view(node: Any, actuator: str, lockstep: bool) -> LiveView | None:
    """Declare the plant's ``foxglove_*`` parameters and start the view (None when off)."""
    port = C.declare(node, 'foxglove_port', 0, 'live view: Foxglove WebSocket port '
                     f'(0: off; {DEFAULT_PORT} is the app\'s default)')
    host = C.declare(node, 'foxglove_host', DEFAULT_HOST, 'live view: address to bind '
                     '(127.0.0.1: this machine only; 0.0.0.0: every interface)')
    wait = C.declare(node, 'foxglove_wait', False, 'live view: before tick 0, wait until a '
                     'client subscribes the joint state')
    if not port:
        if wait:
            raise C.NodeConfigError('parameter foxglove_wait: needs foxglove_port')
        return None
    if not 0 < port < 65536:
        raise C.NodeConfigError(f'parameter foxglove_port: {port} is no TCP port (1-65535)')
    try:
        view = LiveView(actuator, host, port, lockstep, wait)
    except Exception as exc:  # the SDK raises RuntimeError/OSError-like errors on bind
        raise C.NodeConfigError(f'parameter foxglove_port: cannot serve on {host}:{port}: '
                                f'{exc}') from None
    node.get_logger().info(f'live view: Foxglove WebSocket on ws://{host}:{view.port}')
    return view
