"""Live view of the plant over the Foxglove WebSocket protocol (``foxglove-sdk``).

With ``foxglove_port`` set (0: off), the plant starts a view process (this module's
``main``) that hosts the Foxglove WebSocket server, and feeds it through a pipe: in each
slot of ``1 / foxglove_rate`` of stamp time the first tick's state (12 doubles and its
stamp) and the first valve command received; every /diagnostics. The view process packs
them as the topics carry them: channels named as the bench's topics with their ROS 2
schemas (``ros2msg`` definitions, ``cdr`` messages: SI, pressures absolute Pa), each
message timestamped with its tick's stamp (sim time in lockstep, ROS time in real time),
the unstamped Float64 topics included.

What it costs the real-time plant (docs/live_view.md, benchmarks/bench_foxglove.py and
bench_realtime.py --foxglove): a comparison a tick; on a due tick one ``struct.pack`` of
107 bytes; every BATCH_NS of stamp time one ``os.write`` of what was queued. The pipe is
non-blocking and the view process polls it, so a write wakes nobody and never waits: when
the view falls behind, records are dropped (counted). Serving from inside the plant cost
~90 us of the tick thread per sent tick (eleven SDK ``log`` calls) and ran the SDK's threads
next to the tick; a node subscribing the topics over DDS would add one more reader to every
plant publisher and could not know the stamps of the unstamped topics (spool, flows,
command).
"""

from __future__ import annotations

import argparse
import collections
import fcntl
import operator
import os
import select
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import common as C
from hydrobench.nodes import sensors as M

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
DEFAULT_RATE = 100.0
"""Hz: the view's default rate, a scope's refresh; the bag keeps every tick."""
POLL_S = 0.01
"""The view process reads the pipe every this long, s."""
FLUSH_S = 0.5
"""After the plant's end, the view serves this long before it stops, s."""
START_TIMEOUT_S = 60.0
"""The plant gives up on a view process that has not said it serves within this long."""

RECORD = struct.Struct('<BHq')
"""A record of the pipe: kind, payload length, stamp ns; then the payload."""
TICK, COMMAND, DIAGNOSTICS = 1, 2, 3
FIELDS = (*(f for _, f in S.FLOAT_FIELDS), *(f for _, f in S.PRESSURE_FIELDS),
          'position', 'velocity', 'effort')
"""The Sample fields of a tick record, in order."""
_values = operator.attrgetter(*FIELDS)
TICK_VALUES = struct.Struct(f'<{len(FIELDS)}d')
TICK_RECORD = struct.Struct(f'<BHq{len(FIELDS)}d')
"""A whole tick record (RECORD, then TICK_VALUES), packed in one call."""
MAX_RECORD = 4096
"""Longer writes are not sent: up to PIPE_BUF a non-blocking write is all or nothing."""
MAX_BATCH = 3072
"""A batch this long is written at once (a tick record and commands still fit after it)."""
BATCH_NS = 50_000_000
"""The plant writes what it queued for the view every this long of stamp time, ns."""


def _schema(msgtype: str) -> Any:
    """The ``ros2msg`` schema of ``msgtype`` (its definition with dependencies, as in MCAP)."""
    from foxglove import Schema

    from hydrobench.io.bag import TYPESTORE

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
    """The Foxglove WebSocket server of the view process, one channel per bench topic.

    ``tick(values, t_ns)`` logs a tick's state (TICK_VALUES order), ``command(raw, t_ns)``
    and ``diagnostics(raw, t_ns)`` CDR bytes. ``on_joint`` is called once, when a client
    first subscribes the joint state.
    """

    def __init__(self, actuator: str, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 lockstep: bool = False, on_joint: Callable[[], None] | None = None) -> None:
        import foxglove
        from foxglove import Channel, Context
        from foxglove.websocket import Capability

        self.context = Context()

        def channel(topic: str, msgtype: str) -> Any:
            return Channel(topic, schema=_schema(msgtype), message_encoding='cdr',
                           context=self.context)

        self.floats = [channel(topic, T.FLOAT64) for topic, _ in S.FLOAT_FIELDS]
        self.pressures = [channel(topic, T.FLUID_PRESSURE) for topic, _ in S.PRESSURE_FIELDS]
        self.joint = channel(S.joint_topic(actuator), T.JOINT_STATE)
        self.joint_name = S.JOINT_NAMES[actuator].encode() + b'\x00'
        self.joint_struct = M.joint_state_cdr(S.JOINT_NAMES[actuator])
        self.command_channel = channel(T.VALVE_COMMAND.name, T.FLOAT64)
        self.diag_channel = channel(T.DIAGNOSTICS.name, T.DIAGNOSTIC_ARRAY)
        self.clock = channel(T.CLOCK_TOPIC.name, T.CLOCK) if lockstep else None
        self.lockstep = lockstep
        self.on_joint = on_joint
        self.joint_seen = False
        self.listener = _Listener(self._joint_check)
        self.server = foxglove.start_server(
            name='hydrobench', host=host, port=port, context=self.context,
            capabilities=[Capability.Time] if lockstep else [],
            server_listener=self.listener)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.port)

    def _joint_check(self) -> None:
        if not self.joint_seen and self.joint.id() in self.listener.subscribed():
            self.joint_seen = True
            if self.on_joint is not None:
                self.on_joint()

    def tick(self, values: Sequence[float], t_ns: int) -> None:
        """Log one tick's state stamped ``t_ns`` (lockstep: /clock and the server's time)."""
        if self.lockstep:
            self.clock.log(M.clock_cdr(t_ns), log_time=t_ns)
            self.server.broadcast_time(t_ns)
        nf = len(self.floats)
        for chan, value in zip(self.floats, values[:nf], strict=True):
            chan.log(M.FLOAT64_CDR.pack(M.CDR_LE, value), log_time=t_ns)
        sec, nsec = divmod(t_ns, C.NS)
        for chan, value in zip(self.pressures, values[nf:nf + len(self.pressures)],
                               strict=True):
            chan.log(M.FLUID_PRESSURE_CDR.pack(M.CDR_LE, sec, nsec, 1, b'', value, 0.0),
                     log_time=t_ns)
        position, velocity, effort = values[-3:]
        self.joint.log(self.joint_struct.pack(
            M.CDR_LE, sec, nsec, 1, b'', 1, len(self.joint_name), self.joint_name,
            1, position, 1, velocity, 1, effort), log_time=t_ns)

    def command(self, raw: bytes, t_ns: int) -> None:
        """Log a received valve command (its CDR bytes) at ``t_ns``."""
        self.command_channel.log(raw, log_time=t_ns)

    def diagnostics(self, raw: bytes, t_ns: int) -> None:
        """Log a DiagnosticArray (CDR bytes) at ``t_ns``."""
        self.diag_channel.log(raw, log_time=t_ns)

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        self.server.stop()


class LiveViewFeed:
    """The plant's side: starts the view process and feeds it (see the module docstring).

    ``tick(sample, t_ns)``, ``command(raw, t_ns)``, ``diagnostics(msg, t_ns)`` send what is
    due; with ``wait``, ``ready()`` is False until a client subscribes the joint state.
    Raises NodeConfigError if the view process cannot serve.
    """

    def __init__(self, actuator: str, host: str, port: int, lockstep: bool = False,
                 wait: bool = False, every_ns: int = 0) -> None:
        cmd = [sys.executable, '-m', __name__, actuator, host, str(port)]
        self.proc = subprocess.Popen(cmd + (['--lockstep'] if lockstep else []),
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        status = _read_line(self.proc.stdout.fileno(), START_TIMEOUT_S)
        if not status.startswith('ready '):
            self.proc.kill()
            self.proc.wait()
            raise C.NodeConfigError(
                f'parameter foxglove_port: cannot serve on {host}:{port}: '
                + (status.removeprefix('error ') or 'the view process did not start'))
        self.port = int(status.split()[1])
        self.fd = self.proc.stdin.fileno()
        self.status_fd = self.proc.stdout.fileno()
        for fd in (self.fd, self.status_fd):
            fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) | os.O_NONBLOCK)
        self.wait = wait
        self.subscribed = False
        self.every_ns = max(1, every_ns)
        self.last_slot_ns = self.last_command_slot_ns = -(1 << 62)
        self.dropped = 0
        self.broken = False
        self.pending: collections.deque[bytes] = collections.deque()
        """Command records, sent with the next tick's (append/popleft: thread-safe)."""
        self.batch = b''
        self.batch_since_ns = 0

    def _send(self, record: bytes) -> None:
        if self.broken:
            return
        if len(record) > MAX_RECORD:
            self.dropped += 1
            return
        try:
            os.write(self.fd, record)
        except BlockingIOError:
            self.dropped += 1
        except OSError:  # the view process is gone; the plant goes on without it
            self.broken = True

    def tick(self, sample: Any, t_ns: int) -> None:
        """Queue the tick's state if a slot of the view's rate starts at ``t_ns``; every
        BATCH_NS of stamp time, write what is queued (commands included) at once."""
        slot = t_ns - t_ns % self.every_ns
        if slot <= self.last_slot_ns:
            return
        self.last_slot_ns = slot
        batch = self.batch + TICK_RECORD.pack(TICK, TICK_VALUES.size, t_ns, *_values(sample))
        pending = self.pending
        while pending:
            batch += pending.popleft()
        if len(batch) > MAX_BATCH or t_ns - self.batch_since_ns >= BATCH_NS:
            self._send(batch)
            batch = b''
            self.batch_since_ns = t_ns
        self.batch = batch

    def command(self, raw: bytes, t_ns: int) -> None:
        """Queue a received command (CDR bytes) if it is the first of its slot."""
        slot = t_ns - t_ns % self.every_ns
        if slot > self.last_command_slot_ns:
            self.last_command_slot_ns = slot
            self.pending.append(RECORD.pack(COMMAND, len(raw), t_ns) + bytes(raw))

    def diagnostics(self, msg: Any, t_ns: int) -> None:
        """Send a DiagnosticArray, after what is queued (the plant's last diagnostics, after
        the last tick, thus flush the view). Called from the thread that ticks."""
        from rclpy.serialization import serialize_message

        raw = serialize_message(msg)
        record = RECORD.pack(DIAGNOSTICS, len(raw), t_ns) + raw
        pending = self.pending
        while pending:
            self.batch += pending.popleft()
        if self.batch and len(self.batch) + len(record) > MAX_RECORD:
            self._send(self.batch)
            self.batch = b''
        self._send(self.batch + record)
        self.batch = b''

    def ready(self) -> bool:
        """False while ``wait`` and no client subscribes the joint state."""
        if self.wait and not self.subscribed:
            try:
                self.subscribed = b'subscribed' in os.read(self.status_fd, 4096)
            except BlockingIOError:
                pass
        return self.subscribed or not self.wait

    def close(self) -> None:
        """End the view process (its clients are disconnected)."""
        self.proc.stdin.close()
        try:
            self.proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _read_line(fd: int, timeout: float) -> str:
    """One status line of the view process ('' on EOF or timeout)."""
    data = b''
    while not data.endswith(b'\n'):
        ready, _, _ = select.select([fd], [], [], timeout)
        chunk = os.read(fd, 1) if ready else b''
        if not chunk:
            break
        data += chunk
    return data.decode(errors='replace').strip()


def declare_live_view(node: Any, actuator: str, lockstep: bool) -> LiveViewFeed | None:
    """Declare the plant's ``foxglove_*`` parameters and start the view (None when off)."""
    port = C.declare(node, 'foxglove_port', 0, 'live view: Foxglove WebSocket port '
                     f'(0: off; {DEFAULT_PORT} is the app\'s default)')
    host = C.declare(node, 'foxglove_host', DEFAULT_HOST, 'live view: address to bind '
                     '(127.0.0.1: this machine only; 0.0.0.0: every interface)')
    wait = C.declare(node, 'foxglove_wait', False, 'live view: before tick 0, wait until a '
                     'client subscribes the joint state')
    rate = C.declare(node, 'foxglove_rate', DEFAULT_RATE, 'live view: messages per topic and '
                     'second of stamp time, Hz (0: every tick)')
    if not port:
        if wait:
            raise C.NodeConfigError('parameter foxglove_wait: needs foxglove_port')
        return None
    if not 0 < port < 65536:
        raise C.NodeConfigError(f'parameter foxglove_port: {port} is no TCP port (1-65535)')
    if rate < 0:
        raise C.NodeConfigError(f'parameter foxglove_rate: {rate:g} Hz must be >= 0')
    view = LiveViewFeed(actuator, host, port, lockstep, wait,
                        round(C.NS / rate) if rate else 0)
    node.get_logger().info(f'live view: Foxglove WebSocket on ws://{host}:{view.port}')
    return view


def main(argv: Sequence[str] | None = None) -> int:
    """The view process: serve, then log the records read from stdin until EOF."""
    parser = argparse.ArgumentParser(prog='foxglove_view', description=main.__doc__)
    parser.add_argument('actuator', choices=sorted(S.JOINT_NAMES))
    parser.add_argument('host')
    parser.add_argument('port', type=int)
    parser.add_argument('--lockstep', action='store_true')
    args = parser.parse_args(argv)
    if hasattr(os, 'sched_setscheduler'):  # never real-time, whatever the plant runs at
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    out = sys.stdout

    def say(line: str) -> None:
        out.write(line + '\n')
        out.flush()

    try:
        view = LiveView(args.actuator, args.host, args.port, args.lockstep,
                        on_joint=lambda: say('subscribed'))
    except Exception as exc:  # the SDK's bind error (a RuntimeError) or a bad host
        say(f'error {exc}')
        return 1
    say(f'ready {view.port}')
    handlers = {COMMAND: view.command, DIAGNOSTICS: view.diagnostics}
    try:
        for kind, t_ns, payload in _records(sys.stdin.fileno()):
            if kind == TICK:
                view.tick(TICK_VALUES.unpack(payload), t_ns)
            elif kind in handlers:
                handlers[kind](payload, t_ns)
        time.sleep(FLUSH_S)  # the plant is done: let the clients have the last messages
    except KeyboardInterrupt:
        pass
    finally:
        view.close()
    return 0


def _records(fd: int) -> Iterator[tuple[int, int, bytes]]:
    """(kind, stamp, payload) of the records of ``fd`` until EOF.

    The pipe is polled every POLL_S, not waited on: a writer then never wakes this process,
    so a write costs the plant's tick only the copy.
    """
    os.set_blocking(fd, False)
    buffer = b''
    while True:
        try:
            chunk = os.read(fd, 1 << 16)
        except BlockingIOError:
            time.sleep(POLL_S)
            continue
        if not chunk:
            return
        buffer += chunk
        start = 0
        while len(buffer) - start >= RECORD.size:
            kind, length, t_ns = RECORD.unpack_from(buffer, start)
            end = start + RECORD.size + length
            if end > len(buffer):
                break
            yield kind, t_ns, buffer[start + RECORD.size:end]
            start = end
        buffer = buffer[start:]


if __name__ == '__main__':
    sys.exit(main())
