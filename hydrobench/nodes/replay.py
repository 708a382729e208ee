"""``hydrobench replay``: republish a bag on its topics with the recorded timing.

Like ``ros2 bag play`` for the options the bench needs: ``--rate``, ``--loop``,
``--clock [HZ]``, ``--start-offset``, ``--topics``, ``--remap`` and a bounded wait for
subscribers. The bag is streamed (rosbags decompresses one MCAP chunk at a time) and each
message is published as its recorded CDR bytes, so no (de)serialisation happens here.

Timing: message ``i`` with log time ``t_i`` is due at ``anchor + (t_i - t_start) / rate`` on
``time.perf_counter_ns``, where the anchor is the wall instant of the start; every wait
aims at that absolute instant, so sleep errors and late messages never accumulate (a late
message goes out at once and the next ones are on schedule again).
"""

from __future__ import annotations

import argparse
import importlib
import queue
import re
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from hydrobench.io.errors import BagError
from hydrobench.model.errors import HydrobenchError

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.publisher import Publisher
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import Connection

NS = 1_000_000_000
DEFAULT_CLOCK_HZ = 40.0
"""``--clock`` without a value publishes at this rate, as ``ros2 bag play --clock`` does."""
_SLEEP_MAX_S = 0.05
"""Longest single sleep, so Ctrl-C and SIGTERM are handled promptly."""
_SWITCH_INTERVAL_S = 0.0002
"""GIL switch interval while replaying: the publisher waits this long at most for the reader."""
_EXTRA_READ_ERRORS = (MemoryError, OverflowError, EOFError)
"""What rosbags raises on garbage lengths besides hydrobench.io.bag's read errors."""
_TOPIC_RE = re.compile(r'^/?[A-Za-z_~{][A-Za-z0-9_/{}~]*$')


class ReplayError(HydrobenchError):
    """Bad replay options or a bag that cannot be replayed."""


@dataclass
class ReplayOptions:
    """What to replay and how; see ``add_arguments`` for the meaning of each field."""

    bag: str
    rate: float = 1.0
    loop: bool = False
    clock_hz: float | None = None
    start_offset: float = 0.0
    topics: list[str] | None = None
    remaps: dict[str, str] = field(default_factory=dict)
    wait_subscribers: int = 0
    wait_timeout: float = 10.0
    delay: float = 0.0
    quiet: bool = False

    def check(self) -> None:
        """Raise ReplayError for values that make no sense."""
        if not self.rate > 0 or self.rate == float('inf'):
            raise ReplayError(f'--rate must be a positive number, got {self.rate:g}')
        if self.clock_hz is not None and not 0 <= self.clock_hz < float('inf'):
            raise ReplayError(f'--clock must be >= 0 Hz, got {self.clock_hz:g}')
        if not 0 <= self.start_offset < float('inf'):
            raise ReplayError(f'--start-offset must be >= 0 s, got {self.start_offset:g}')
        if self.wait_subscribers < 0:
            raise ReplayError(f'--wait-subscribers must be >= 0, got {self.wait_subscribers}')
        if not 0 <= self.wait_timeout < float('inf'):
            raise ReplayError(f'--wait-timeout must be >= 0 s, got {self.wait_timeout:g}')
        if not 0 <= self.delay < float('inf'):
            raise ReplayError(f'--delay must be >= 0 s, got {self.delay:g}')


@dataclass
class ReplayStats:
    """Outcome of a replay: messages sent, passes, wall time and worst lateness."""

    messages: int = 0
    clock_messages: int = 0
    passes: int = 0
    wall_s: float = 0.0
    max_late_ms: float = 0.0


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``['a:=b', ...]`` as ``{'/a': '/b', ...}`` (names made absolute); ReplayError if bad."""
    remaps: dict[str, str] = {}
    for item in items:
        old, sep, new = item.partition(':=')
        if not sep or not old or not new:
            raise ReplayError(f'--remap {item!r}: expected OLD:=NEW')
        old, new = _absolute(old), _absolute(new)
        for name in (old, new):
            if not _TOPIC_RE.match(name) or '//' in name or name.endswith('/'):
                raise ReplayError(f'--remap {item!r}: {name!r} is not a valid topic name')
        if old in remaps:
            raise ReplayError(f'--remap: {old} is remapped twice')
        remaps[old] = new
    return remaps


def _one_line(text: str) -> str:
    """``text`` with its line breaks and runs of blanks as single spaces."""
    return ' '.join(text.split())


def _absolute(name: str) -> str:
    return name if name.startswith('/') else '/' + name


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Type``; ReplayError if it is not installed."""
    pkg, _, name = msgtype.rpartition('/')
    try:
        return getattr(importlib.import_module(pkg.replace('/', '.')), name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ReplayError(f'message type {msgtype} is not installed for rclpy: {err}') from err


class BagSource:
    """An opened, checked bag: the selected connections and their (re)startable stream."""

    def __init__(self, path: str, topics: Sequence[str] | None, start_offset: float) -> None:
        from hydrobench.io.bag_reader import _bag_dir, _open_reader

        self.path = _bag_dir(path)
        try:
            self.reader: AnyReader = _open_reader(self.path)
        except BagError as err:
            raise ReplayError(_one_line(str(err))) from err
        except _EXTRA_READ_ERRORS as err:
            raise ReplayError(_one_line(f'cannot open bag {self.path}: {err!r}')) from err
        try:
            self._select(topics, start_offset)
        except BaseException:
            self.reader.close()
            raise

    def _select(self, topics: Sequence[str] | None, start_offset: float) -> None:
        conns = list(self.reader.connections)
        have = sorted({c.topic for c in conns})
        if topics is not None:
            wanted = {_absolute(t) for t in topics}
            missing = wanted - set(have)
            if missing:
                raise ReplayError(
                    f'topic {", ".join(sorted(missing))} not in bag {self.path} '
                    f'(topics: {", ".join(have) or "none"})'
                )
            conns = [c for c in conns if c.topic in wanted]
        types: dict[str, str] = {}
        for conn in conns:
            if types.setdefault(conn.topic, conn.msgtype) != conn.msgtype:
                raise ReplayError(f'bag {self.path}: topic {conn.topic} has two message types')
        self.connections: list[Connection] = conns
        self.types = types
        self.count = sum(c.msgcount for c in conns)
        if self.count == 0:
            raise ReplayError(f'bag {self.path} has no messages to replay')
        self.bag_start = self.reader.start_time
        self.start = self.bag_start + round(start_offset * NS)
        self.end = self.reader.end_time
        if self.start >= self.end and start_offset > 0:
            span = (self.end - self.bag_start) / NS
            raise ReplayError(
                f'--start-offset {start_offset:g} s is past the end of the bag ({span:g} s)'
            )

    def messages(self) -> Iterator[tuple[str, int, bytes]]:
        """Stream ``(topic, t_ns, cdr)`` from the start offset in log-time order."""
        from hydrobench.io.bag_reader import _READ_ERRORS

        try:
            for conn, t_ns, raw in self.reader.messages(self.connections, start=self.start):
                yield conn.topic, t_ns, raw
        except (*_READ_ERRORS, *_EXTRA_READ_ERRORS) as err:
            raise ReplayError(_one_line(f'bag {self.path} is corrupt: {err!r}')) from err

    def close(self) -> None:
        """Close the bag."""
        self.reader.close()


class _Prefetch:
    """Reads a ``BagSource`` stream in a thread, a bounded number of batches ahead.

    rosbags parses a whole MCAP chunk when the stream reaches it (tens of ms for a 1 MiB
    chunk), which would delay the messages due meanwhile; the thread does that work while
    the publisher sleeps. Memory stays at about two chunks.
    """

    def __init__(self, stream: Iterator[tuple[str, int, bytes]], batch: int = 256,
                 depth: int = 64) -> None:
        self._queue: queue.Queue[list[tuple[str, int, bytes]] | BaseException | None] = (
            queue.Queue(maxsize=depth))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(stream, batch), daemon=True,
                                        name='replay-prefetch')
        self._thread.start()

    def _put(self, item: list[tuple[str, int, bytes]] | BaseException | None) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _read(self, stream: Iterator[tuple[str, int, bytes]], batch: int) -> None:
        try:
            items: list[tuple[str, int, bytes]] = []
            for item in stream:
                items.append(item)
                if len(items) >= batch:
                    if not self._put(items):
                        return
                    items = []
            if items and not self._put(items):
                return
            self._put(None)
        except BaseException as err:  # noqa: BLE001 - handed to the consumer
            self._put(err)
        finally:
            close = getattr(stream, 'close', None)
            if close is not None:
                close()

    def __iter__(self) -> Iterator[tuple[str, int, bytes]]:
        """The messages in order; an error of the reader is raised here."""
        try:
            while True:
                item = self._queue.get()
                if item is None:
                    return
                if isinstance(item, BaseException):
                    raise item
                yield from item
        finally:
            self.close()

    def close(self) -> None:
        """Stop the reader thread and wait for it (briefly)."""
        self._stop.set()
        self._thread.join(timeout=2.0)


def _wait_until(deadline_ns: int) -> None:
    """Sleep until ``perf_counter_ns() >= deadline_ns`` (in slices, so signals get through)."""
    while True:
        left = deadline_ns - time.perf_counter_ns()
        if left <= 0:
            return
        time.sleep(min(left / NS, _SLEEP_MAX_S))


class Replayer:
    """Publishes a ``BagSource`` through one rclpy node (publishers made at construction)."""

    def __init__(self, node: Node, source: BagSource, options: ReplayOptions) -> None:
        from rclpy.exceptions import InvalidTopicNameException
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        from hydrobench.io.topics import CLOCK, CLOCK_TOPIC
        from hydrobench.nodes.common import bench_qos

        self.node = node
        self.source = source
        self.options = options
        self.stats = ReplayStats()
        self.clock_pub: Publisher | None = None
        skip_clock = options.clock_hz is not None
        self.publishers: dict[str, Publisher | None] = {}
        for topic, msgtype in source.types.items():
            if skip_clock and topic == CLOCK_TOPIC.name:
                node.get_logger().warning(f'not replaying the bag\'s {topic}: --clock '
                                          'publishes it')
                self.publishers[topic] = None
                continue
            name = options.remaps.get(topic, topic)
            try:
                self.publishers[topic] = node.create_publisher(
                    message_class(msgtype), name, bench_qos())
            except InvalidTopicNameException as err:
                raise ReplayError(f'invalid topic name {name!r}: {err}') from err
        if skip_clock:
            qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
            self.clock_pub = node.create_publisher(
                message_class(CLOCK), CLOCK_TOPIC.name, qos)

    def wait_for_subscribers(self) -> bool:
        """Wait (at most ``wait_timeout``) for ``wait_subscribers`` on every topic, then delay."""
        opts = self.options
        pubs = [p for p in self.publishers.values() if p is not None]
        ok = True
        if opts.wait_subscribers > 0 and pubs:
            deadline = time.monotonic() + opts.wait_timeout
            while any(p.get_subscription_count() < opts.wait_subscribers for p in pubs):
                if time.monotonic() >= deadline:
                    short = sorted(p.topic_name for p in pubs
                                   if p.get_subscription_count() < opts.wait_subscribers)
                    self.node.get_logger().warning(
                        f'gave up waiting for {opts.wait_subscribers} subscriber(s) after '
                        f'{opts.wait_timeout:g} s on {", ".join(short)}; replaying anyway')
                    ok = False
                    break
                time.sleep(0.01)
        if opts.delay > 0:
            _wait_until(time.perf_counter_ns() + round(opts.delay * NS))
        return ok

    def _clock_cdr(self, t_ns: int) -> bytes:
        from hydrobench.nodes.sensors import clock_cdr

        self.stats.clock_messages += 1
        return clock_cdr(t_ns)

    def run(self) -> ReplayStats:
        """Replay once, or until interrupted with ``loop``; returns the statistics."""
        begin = time.perf_counter_ns()
        while True:
            self._pass()
            self.stats.passes += 1
            if not self.options.loop:
                break
        self.stats.wall_s = (time.perf_counter_ns() - begin) / NS
        return self.stats

    def _pass(self) -> None:
        """One pass over the bag, scheduled against its own start instant."""
        rate = self.options.rate
        t_start = self.source.start
        clock = self.clock_pub
        per_message = clock is not None and self.options.clock_hz == 0
        tick_ns = 0 if clock is None or per_message else round(NS / self.options.clock_hz)
        pubs = self.publishers
        prefetch = _Prefetch(self.source.messages())
        stream = iter(prefetch)
        try:
            first = next(stream, None)
            if first is None:
                return
            anchor = time.perf_counter_ns()
            next_tick = anchor
            max_late = 0
            last_t = t_start
            clock_t = -1
            stats = self.stats
            pending: tuple[str, int, bytes] | None = first
            while pending is not None:
                topic, t_ns, raw = pending
                due = anchor + int((t_ns - t_start) / rate)
                while tick_ns and next_tick <= due:
                    _wait_until(next_tick)
                    clock.publish(self._clock_cdr(t_start + int((next_tick - anchor) * rate)))
                    next_tick += tick_ns
                _wait_until(due)
                late = time.perf_counter_ns() - due
                if late > max_late:
                    max_late = late
                pub = pubs[topic]
                if pub is not None:
                    if per_message and t_ns != clock_t:
                        clock.publish(self._clock_cdr(t_ns))
                        clock_t = t_ns
                    pub.publish(bytes(raw))
                    stats.messages += 1
                last_t = t_ns
                pending = next(stream, None)
            if clock is not None:
                clock.publish(self._clock_cdr(last_t))
            stats.max_late_ms = max(stats.max_late_ms, max_late / 1e6)
        finally:
            prefetch.close()

    def flush(self, timeout_s: float = 2.0) -> None:
        """Wait (bounded) until reliable subscribers acknowledged everything."""
        from hydrobench.nodes.common import flush_publishers

        pubs = [p for p in self.publishers.values() if p is not None]
        if self.clock_pub is not None:
            pubs.append(self.clock_pub)
        flush_publishers(pubs, timeout_s)


def _on_sigterm(signum: int, frame: object) -> None:
    del signum, frame
    raise KeyboardInterrupt


def replay(options: ReplayOptions) -> ReplayStats:
    """Replay a bag as ``options`` say; KeyboardInterrupt (Ctrl-C, SIGTERM) stops it cleanly."""
    options.check()
    source = BagSource(options.bag, options.topics, options.start_offset)
    try:
        unused = set(options.remaps) - set(source.types)
        if unused:
            raise ReplayError(f'--remap of {", ".join(sorted(unused))}: not a replayed topic')
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        previous = signal.signal(signal.SIGTERM, _on_sigterm)
        switch = sys.getswitchinterval()
        sys.setswitchinterval(_SWITCH_INTERVAL_S)
        context = rclpy.Context()
        rclpy.init(args=['hydrobench_replay'], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            from rclpy.node import Node

            node = Node('hydrobench_replay', context=context)
            player = Replayer(node, source, options)
            player.wait_for_subscribers()
            try:
                stats = player.run()
            except KeyboardInterrupt:
                player.flush(0.5)
                raise
            player.flush()
            return stats
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
            signal.signal(signal.SIGTERM, previous)
            sys.setswitchinterval(switch)
    finally:
        source.close()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``hydrobench replay``."""
    parser.add_argument('bag', help='rosbag2 directory (MCAP) or its .mcap file')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='playback speed factor (default 1: recorded timing)')
    parser.add_argument('-l', '--loop', action='store_true',
                        help='start again at the end, until Ctrl-C')
    parser.add_argument('--clock', nargs='?', type=float, const=DEFAULT_CLOCK_HZ, metavar='HZ',
                        help='publish /clock with the bag time at HZ (default '
                             f'{DEFAULT_CLOCK_HZ:g}; 0: with each message)')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the bag')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default all)')
    parser.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW', action='extend',
                        help='publish topic OLD of the bag as NEW')
    parser.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                        help='before starting, wait until every topic has N subscribers')
    parser.add_argument('--wait-timeout', type=float, default=10.0, metavar='S',
                        help='longest wait for --wait-subscribers (default 10 s)')
    parser.add_argument('--delay', type=float, default=0.0, metavar='S',
                        help='sleep S seconds before the first message (discovery)')
    parser.add_argument('--quiet', action='store_true', help='no summary line')


def cmd_replay(args: argparse.Namespace) -> int:
    """``hydrobench replay``: run the replay, print a one-line summary to stderr."""
    options = ReplayOptions(
        bag=args.bag, rate=args.rate, loop=args.loop, clock_hz=args.clock,
        start_offset=args.start_offset, topics=args.topics, remaps=parse_remaps(args.remap),
        wait_subscribers=args.wait_subscribers, wait_timeout=args.wait_timeout,
        delay=args.delay, quiet=args.quiet,
    )
    stats = replay(options)
    if not options.quiet:
        print(f'replayed {stats.messages} messages of {Path(options.bag)} in '
              f'{stats.wall_s:.3f} s (max {stats.max_late_ms:.2f} ms late)', file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m hydrobench.nodes.replay``."""
    parser = argparse.ArgumentParser(prog='hydrobench replay', description=DESCRIPTION)
    add_arguments(parser)
    return parser


DESCRIPTION = ('Republish a bag on its topics with the recorded timing, like ros2 bag play '
               '(docs/replay.md).')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m hydrobench.nodes.replay``: errors as one line, exit 2."""
    args = build_parser().parse_args(argv)
    try:
        return cmd_replay(args)
    except HydrobenchError as exc:
        print(f'hydrobench: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('hydrobench: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
