"""The recorder node: bench topics into an MCAP bag (rosbag2 directory), as CDR straight through.

Subscriptions are raw (no deserialisation) and written, buffered ``WRITE_BATCH`` at a time,
with ``BagWriter.write_raw_many`` (the same file as one ``write_raw`` each). Every
message is logged at the plant's output time it belongs to:

* stamped messages (pressures, joint state): their header stamp;
* the plant's Float64 topics (spool, flows), published once per tick like the joint state:
  the stamp of the joint state of the same tick (the k-th message gets the k-th stamp);
* command and setpoint: in lockstep, by the same pairing (one message per tick); in real
  time, the time they were received (the recorder's clock);
* any other topic: the time received.

Tick-synchronous topics are kept every ``decimation``-th tick and at ``final_tick``, as the
offline run keeps its output samples. Finished chunks are flushed to the OS at once and the
open chunk every ``flush_period``, so a SIGKILLed recorder loses at most that chunk
(``hydrobench.io.recover_bag`` rebuilds the bag; ``hydrobench run`` calls it). SIGINT/SIGTERM
drain what is still queued and close the bag; one that comes while the bag is opened stops
the recorder once it is open. The recorder ends by itself after the final tick (or, a topic
short, after QUIET_S without a message). Its progress publisher exists once the bag is
open: the plant's tick 0 waits for it.
"""

from __future__ import annotations

import collections
import functools
import importlib
import operator
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from std_msgs.msg import UInt8MultiArray, UInt64

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import bulk as B
from hydrobench.nodes import common as C

STAMPED = (T.FLUID_PRESSURE, T.JOINT_STATE, T.DIAGNOSTIC_ARRAY)
PLANT_FLOATS = frozenset(topic for topic, _ in S.FLOAT_FIELDS)
TICK_FLOATS = frozenset((T.VALVE_COMMAND.name, T.SETPOINT.name))
WRITE_BATCH = 1024
"""Messages buffered before they go to the bag writer in one call (and at every flush)."""
_TOPIC = operator.itemgetter(0)
_PAIRED, _STAMPED = '_on_paired', '_on_stamped'
"""Kinds of a bulk slot: the callback its topic has (``_callback_for``)."""
QUIET_S = 0.5
"""After the final tick: end after this long without a message, complete or not."""
MAX_REFERENCES = 100_000
"""Joint-state stamps kept for pairing; older ones are dropped once every topic used them."""


def default_topics(actuator: str) -> list[str]:
    """The topics of an offline bag of ``actuator``: command, sensors, joint state, setpoint."""
    return [
        T.VALVE_COMMAND.name,
        *(topic for topic, _ in S.FLOAT_FIELDS),
        *(topic for topic, _ in S.PRESSURE_FIELDS),
        S.joint_topic(actuator),
        T.SETPOINT.name,
    ]


def message_class(msgtype: str) -> type:
    """The rclpy class of 'pkg/msg/Name'."""
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def parse_topics(entries: Sequence[str]) -> dict[str, str]:
    """Topic -> type from 'name' (a contract topic) or 'name=pkg/msg/Type' entries."""
    result = {}
    for entry in entries:
        name, _, msgtype = entry.partition('=')
        name = name.strip()
        if not msgtype:
            if name not in T.TOPICS:
                raise C.NodeConfigError(f'parameter topics: {name} is not a bench topic; '
                                        'give its type as NAME=pkg/msg/Type')
            msgtype = T.TOPICS[name].msgtype
        try:
            message_class(msgtype.strip())
        except (ValueError, ImportError, AttributeError) as exc:
            raise C.NodeConfigError(f'parameter topics: {entry}: unknown type ({exc})') from exc
        result[name] = msgtype.strip()
    return result


def _cdr_head_ok(raw: bytes) -> bool:
    """Whether ``raw`` starts with a CDR encapsulation header the bag writer takes."""
    return len(raw) >= 4 and raw[0] == 0 and raw[1] <= 1


class RecorderNode(C.BenchNode):
    """Records bench topics into a bag (see the module docstring)."""

    def __init__(self, scenario_arg: str = '') -> None:
        super().__init__('recorder')
        scenario = C.load_scenario_param(self, scenario_arg)
        self.mode = C.clock_mode(self)
        self.lockstep = self.mode == C.LOCKSTEP
        output = C.declare(self, 'output', '', 'bag directory to write (must not exist)')
        overwrite = C.declare(self, 'overwrite', False, 'replace an existing bag at output')
        actuator = C.declare(self, 'actuator', scenario.actuator if scenario else 'cylinder',
                             "'cylinder' or 'motor': which joint state is the time reference")
        topics = C.declare(self, 'topics', default_topics(actuator),
                           "topics to record: bench names or 'name=pkg/msg/Type'")
        decimation = 1
        final_tick = -1
        rate = scenario.rate if scenario is not None else 1000.0
        if scenario is not None:
            decimation = max(1, round(scenario.rate / scenario.output_rate))
            final_tick = round(scenario.duration * scenario.rate)
        self.decimation = C.declare(self, 'decimation', decimation,
                                    'keep every n-th tick of tick-synchronous topics')
        self.final_tick = C.declare(self, 'final_tick', final_tick,
                                    'last tick (always kept; lockstep: end after it), -1: none')
        rate = C.declare(self, 'rate', rate, "the plant's tick rate, Hz (finds the final tick)")
        scenario_name = C.declare(self, 'scenario_name', scenario.name if scenario else '',
                                  "the scenario's name, in the bag's metadata")
        chunk_size = C.declare(self, 'chunk_size', 256 * 1024, 'MCAP chunk size, bytes')
        flush_period = C.declare(self, 'flush_period', 1.0, 'flush the open chunk every, s')
        self.drain_s = C.declare(self, 'drain_timeout', 3.0,
                                 'on SIGINT/SIGTERM: at most this long to take queued messages')
        bulk = C.declare(self, 'bulk', False, "take the plant's sensor topics and joint state "
                         f'from its bulk feed ({B.BULK_TOPIC}), not one subscription each')
        self.expect_command_publishers = C.declare(
            self, 'expect_command_publishers', 0,
            'real time: command publishers to have matched before the bag is announced '
            '(tick 0 waits for that)')
        self.announce_timeout_s = C.declare(
            self, 'announce_timeout', 60.0, 'announce the bag anyway after this long, s')
        if not output:
            raise C.NodeConfigError('give the output parameter: the bag directory')
        if actuator not in S.JOINT_NAMES:
            raise C.NodeConfigError("parameter actuator: must be 'cylinder' or 'motor'")
        if self.decimation < 1 or chunk_size < 1 or not flush_period > 0 or not rate > 0:
            raise C.NodeConfigError('decimation, chunk_size, flush_period and rate must be '
                                    'positive')
        self.final_offset_ns = self.final_tick * C.period_ns(rate) - C.period_ns(rate) // 2
        self.types = parse_topics(topics)
        self.reference = S.joint_topic(actuator)

        self.refs: collections.deque[int] = collections.deque()
        self.ref_base = 0
        self.ref_count = 0
        self.t0_ns: int | None = None
        self.final_seen = False
        self.counts: dict[str, int] = {}
        self.pending: dict[str, collections.deque[bytes]] = {}
        self.paired: set[str] = set()
        self.tick_topics: set[str] = set()
        self.written = 0
        self.malformed = C.Burst()
        self.batch: list[tuple[str, str, int, bytes]] = []
        self.last_message = time.monotonic()
        self.closed = False
        qos = C.bench_qos(C.LOCKSTEP_DEPTH if self.lockstep else 1000)
        self.staged: dict[int, list[tuple[str, str, int, bytes]]] = {}
        self.released = 0
        self.active: set[str] | None = None
        self.subs = {}
        # in lockstep the plant forwards setpoint and command too (nobody else sends them)
        carried = B.bulk_topics(actuator)[:None if self.lockstep else B.JOINT_SLOT + 1] \
            if bulk else []
        self.slot_kinds: dict[int, tuple[str, str, str]] = {}
        """Slot of the bulk feed -> (kind of callback, topic, type): see _on_bulk."""
        self.slot_names: dict[int, str] = {}
        self.bulk_present: set[str] = set()
        for name, msgtype in self.types.items():
            callback = self._callback_for(name, msgtype)
            if name in carried:
                self.slot_kinds[carried.index(name)] = (callback.func.__name__, name, msgtype)
                self.slot_names[carried.index(name)] = name
                continue
            self.subs[name] = self.create_subscription(
                message_class(msgtype), name, callback, qos, raw=True)
        if bulk:
            self.bulk_sub = self.create_subscription(UInt8MultiArray, B.BULK_TOPIC,
                                                     self._on_bulk, qos, raw=True)
        self.progress = UInt64()
        # lockstep flushes every flush_period of sim time, at a tick boundary, so that chunks
        # (and so the file) are the same every run; real time flushes on the wall clock
        self.flush_ticks = max(1, round(flush_period * rate))
        self.flush_timer = self.create_timer(flush_period, self._flush, clock=C.steady_clock())
        # the bag last: DDS discovers the subscriptions meanwhile (its own threads), and
        # nothing is taken before the executor spins
        from hydrobench.io.bag import BagWriter

        path = Path(output)
        _make_room(path, overwrite)
        custom = {'hydrobench.clock_mode': self.mode}
        if scenario_name:
            custom['hydrobench.scenario'] = scenario_name
        self.writer = BagWriter(path, chunk_size=chunk_size, custom_data=custom)
        self.path = path
        self.get_logger().info(f'recording {len(self.types)} topics into {path} ({self.mode})')
        # after the bag (and its line, so that a log shows tick 0 after it): a plant that
        # expects a recorder waits for this publisher before tick 0, so no tick comes before
        # the bag can take it, and a recorder stopped at start-up leaves a bag (empty, closed)
        self.progress_pub: Any = None
        self.announce_timer: Any = None
        self.built_ns = time.monotonic_ns()
        if self._commands_matched():
            self._announce()
        else:  # a sample a reader takes before it matched its writer waits for the
            # writer's next heartbeat, 3 s for a foreign controller's: not in this bag
            self.announce_timer = self.create_timer(C.READY_POLL_S, self._announce_when_ready,
                                                    clock=C.steady_clock())

    def _commands_matched(self) -> bool:
        """Whether the command subscription (real time) has its expected publishers."""
        sub = self.subs.get(T.VALVE_COMMAND.name)
        return (self.lockstep or sub is None
                or sub.get_publisher_count() >= self.expect_command_publishers)

    def _announce_when_ready(self) -> None:
        late = time.monotonic_ns() - self.built_ns > self.announce_timeout_s * C.NS
        if not (self._commands_matched() or late):
            return
        self.announce_timer.cancel()
        if late:
            self.get_logger().warning(
                f'{T.VALVE_COMMAND.name}: {self.expect_command_publishers} publisher(s) '
                f'expected, none matched within {self.announce_timeout_s:g} s: recording')
        self._announce()

    def _announce(self) -> None:
        """The progress publisher: a plant that expects a recorder starts once it sees it."""
        self.progress_pub = self.create_publisher(UInt64, C.RECORDER_PROGRESS,
                                                  C.progress_qos())

    def _callback_for(self, name: str, msgtype: str) -> Callable[[bytes], None]:
        """The raw callback of one topic, by how its log time is found (a partial: cheaper
        to call than a lambda, once a message)."""
        self.counts[name] = 0
        if name == self.reference:
            self.tick_topics.add(name)
            return functools.partial(self._on_reference, name, msgtype)
        if name in PLANT_FLOATS or (self.lockstep and name in TICK_FLOATS):
            self.paired.add(name)
            self.tick_topics.add(name)
            self.pending[name] = collections.deque()
            return functools.partial(self._on_paired, name, msgtype)
        if msgtype in STAMPED and name in T.TOPICS and msgtype != T.DIAGNOSTIC_ARRAY:
            self.tick_topics.add(name)
            return functools.partial(self._on_stamped, name, msgtype)
        return functools.partial(self._on_other, name, msgtype)

    def _keep(self, index: int) -> bool:
        return index % self.decimation == 0 or index == self.final_tick

    def _write(self, name: str, msgtype: str, t_ns: int, raw: bytes) -> None:
        if not self.closed:
            self.batch.append((name, msgtype, t_ns, raw))
            self.written += 1
            if len(self.batch) >= WRITE_BATCH:
                self._write_batch()

    def _write_batch(self) -> None:
        """Hand the buffered messages to the writer at once (before any flush or close).

        A message that is no CDR (a foreign publisher's raw bytes) is left out, counted and
        logged once per burst: the writer takes the ones before it, then the rest.
        """
        batch, self.batch = self.batch, []
        while batch:
            try:
                self.writer.write_raw_many(batch)
                return
            except ValueError:
                bad = next((k for k, m in enumerate(batch) if not _cdr_head_ok(m[3])), None)
                if bad is None:
                    raise
            name = batch[bad][0]
            self.written -= 1
            if self.malformed.hit(time.monotonic_ns()):
                self.get_logger().warning(f'{name}: leaving out a message that is not CDR '
                                          f'({len(batch[bad][3])} bytes, bad encapsulation '
                                          'header)')
            batch = batch[bad + 1:]

    def _write_tick(self, index: int, name: str, msgtype: str, t_ns: int, raw: bytes) -> None:
        """Write a message of tick ``index``; lockstep: in a fixed order within the tick.

        The messages of one tick come from several processes in any order; staged until
        every topic with a publisher has delivered the tick, they are written sorted by
        topic, so two runs give the same bag file.
        """
        if not self.lockstep or index < self.released:
            self._write(name, msgtype, t_ns, raw)
            return
        staged = self.staged.setdefault(index, [])
        staged.append((name, msgtype, t_ns, raw))
        # every tick kept: released is the least count of the active topics after each
        # call, so only the last message of the oldest staged tick can complete one
        if self.active is None or (self.decimation == 1 and (
                index != self.released or len(staged) < len(self.active))):
            return
        ready = min(self.counts[t] for t in self.active)
        while self.released < ready:
            self._release(self.released)

    def _release(self, index: int) -> None:
        staged = self.staged.pop(index, None)
        if staged and not self.closed:  # as _write one by one, the tick's at once
            staged.sort(key=_TOPIC)
            self.batch += staged
            self.written += len(staged)
            if len(self.batch) >= WRITE_BATCH:
                self._write_batch()
        self.released = index + 1
        if self.released % C.PROGRESS_EVERY == 0:
            # lockstep flow control: ticks with every topic in, so that no publisher (a
            # foreign one with a short history) runs too far ahead of any topic's reader
            self._report(self.released)
        if self.released % self.flush_ticks == 0 and not self.closed:
            self._write_batch()
            self.writer.flush()

    def _report(self, ticks: int) -> None:
        if not self.done.done() and self.progress_pub is not None:
            self.progress.data = ticks
            self.progress_pub.publish(self.progress)

    def _on_bulk(self, raw: bytes) -> None:
        """Ticks of the plant's bulk feed: each message as its own topic's callback would
        take it, inlined (a tick is a dozen messages: one call each cost the recorder more
        than the plant's tick), and the ticks complete released once per group.

        Releasing after the group, not after the message that completes a tick, writes the
        same bytes: every topic of the feed is active, so none of its messages is older than
        the oldest staged tick (see ``_write_tick``).
        """
        self.last_message = time.monotonic()
        kinds, counts, pending = self.slot_kinds, self.counts, self.pending
        decimation, final_tick = self.decimation, self.final_tick
        for records in B.unpack(raw):
            if self.t0_ns is None:  # the topics a tick is complete with (see _on_reference)
                carried = B.mask(raw)
                self.bulk_present = {name for s, name in self.slot_names.items()
                                     if carried >> s & 1}
            for slot, cdr in records:
                entry = kinds.get(slot)
                if entry is None:
                    continue
                kind, name, msgtype = entry
                if kind != _PAIRED and kind != _STAMPED:  # the reference, any other topic
                    getattr(self, kind)(name, msgtype, cdr)
                    continue
                index = counts[name]
                if kind == _PAIRED:
                    queue = pending[name]
                    if queue or index >= self.ref_count:
                        queue.append(cdr)
                        continue
                    t_ns = self._paired_stamp(index)
                else:
                    t_ns = C.cdr_stamp_ns(cdr)
                counts[name] = index + 1
                if index % decimation == 0 or index == final_tick:
                    if not self.lockstep or index < self.released:
                        self._write(name, msgtype, t_ns, cdr)
                    else:
                        self.staged.setdefault(index, []).append((name, msgtype, t_ns, cdr))
            if self.lockstep and self.active is not None:
                ready = min(counts[t] for t in self.active)
                while self.released < ready:
                    self._release(self.released)
            self._check_done()

    def _on_reference(self, name: str, msgtype: str, raw: bytes) -> None:
        self.last_message = time.monotonic()
        index = self.ref_count
        t_ns = C.cdr_stamp_ns(raw)
        if self.t0_ns is None:
            self.t0_ns = t_ns
            # the handshake has every publisher in place before tick 0: these are the topics
            # a tick is complete with
            self.active = {t for t in self.tick_topics
                           if t in self.subs and self.subs[t].get_publisher_count()}
            self.active |= self.bulk_present
            self.active.add(name)
        if self.final_tick >= 0 and t_ns - self.t0_ns >= self.final_offset_ns:
            self.final_seen = True
        self.refs.append(t_ns)
        self.ref_count += 1
        self.counts[name] += 1
        if self._keep(index):
            self._write_tick(index, name, msgtype, t_ns, raw)
        if not self.lockstep and self.ref_count % C.PROGRESS_EVERY == 0:
            self._report(self.ref_count)
        for topic, queue in self.pending.items():
            while queue and self.counts[topic] < self.ref_count:
                self._write_paired(topic, self.types[topic], queue.popleft())
        self._check_done()

    def _write_paired(self, name: str, msgtype: str, raw: bytes) -> None:
        index = self.counts[name]
        self.counts[name] = index + 1
        if self._keep(index):
            self._write_tick(index, name, msgtype, self._paired_stamp(index), raw)

    def _paired_stamp(self, index: int) -> int:
        """The log time of a paired topic's ``index``-th message: the joint-state stamp of
        the same tick (now, if that stamp was dropped already)."""
        if index >= self.ref_base:
            return self.refs[index - self.ref_base]
        return self.get_clock().now().nanoseconds

    def _on_paired(self, name: str, msgtype: str, raw: bytes) -> None:
        self.last_message = time.monotonic()
        queue = self.pending[name]
        if queue or self.counts[name] >= self.ref_count:
            queue.append(raw)
        else:
            self._write_paired(name, msgtype, raw)
            self._check_done()

    def _on_stamped(self, name: str, msgtype: str, raw: bytes) -> None:
        self.last_message = time.monotonic()
        index = self.counts[name]
        self.counts[name] = index + 1
        if self._keep(index):
            # too short for a header (a foreign publisher's bytes): stamped on arrival
            t_ns = C.cdr_stamp_ns(raw) if len(raw) >= 12 else self.get_clock().now().nanoseconds
            self._write_tick(index, name, msgtype, t_ns, raw)
        self._check_done()

    def _on_other(self, name: str, msgtype: str, raw: bytes) -> None:
        self.last_message = time.monotonic()
        self.counts[name] += 1
        self._write(name, msgtype, self.get_clock().now().nanoseconds, raw)

    def _check_done(self) -> None:
        """End once the final tick is in and every tick topic in use has caught up with it."""
        if not self.final_seen:
            return
        need = self.ref_count
        if all(self.counts[t] >= need or self.counts[t] == 0 for t in self.tick_topics):
            if not any(self.pending.values()):
                self.request_stop(0, 'final tick recorded')

    def _flush(self) -> None:
        """Hand the open chunk to the OS; drop pairing stamps every topic has used; end
        once the final tick is in and nothing came for QUIET_S (a topic that stopped short,
        as the commands of a controller that died, is never complete)."""
        if self.closed:
            return
        if self.final_seen and time.monotonic() - self.last_message > QUIET_S:
            short = sorted(t for t in self.tick_topics
                           if 0 < self.counts[t] < self.ref_count)
            self.get_logger().warning(
                'final tick recorded, but ' + ', '.join(
                    f'{t} has {self.counts[t]} of {self.ref_count} ticks' for t in short)
                + f'; nothing came for {QUIET_S:g} s: closing')
            self.request_stop(0, 'final tick recorded')
        if not self.lockstep:
            self._write_batch()
            self.writer.flush()
        # lockstep: a topic with a publisher that has not delivered yet still needs them all
        used = [self.counts[t] for t in self.paired
                if self.counts[t] > 0 or (self.active is not None and t in self.active)]
        keep_from = min(used) if used else self.ref_base
        if len(self.refs) > MAX_REFERENCES:
            keep_from = max(keep_from, self.ref_count - MAX_REFERENCES)
        while self.ref_base < keep_from and self.refs:
            self.refs.popleft()
            self.ref_base += 1

    def finish(self, executor: Any) -> None:
        """Take what is still queued (until quiet for 0.3 s, bounded), then close the bag.

        Progress reports have stopped, so a lockstep plant pauses within its recorder window
        and the drain ends; in real time it ends after ``drain_timeout`` at the latest.
        """
        if self.stop_reason != 'final tick recorded':
            deadline = time.monotonic() + self.drain_s
            while time.monotonic() < deadline and time.monotonic() - self.last_message < 0.3:
                executor.spin_once(timeout_sec=0.05)
        for index in sorted(self.staged):
            self._release(index)
        self._write_batch()
        self.closed = True
        self.flush_timer.cancel()
        self.writer.close()
        left_out = f' ({self.malformed.count} not CDR left out)' if self.malformed.count else ''
        self.get_logger().info(f'closed {self.path}: {self.written} messages{left_out}')


def _make_room(path: Path, overwrite: bool) -> None:
    """Remove an existing bag at ``path`` if allowed; never anything that is not a bag."""
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        return
    if not overwrite:
        raise C.NodeConfigError(f'{path} exists; remove it or set overwrite:=true')
    is_bag = (path / 'metadata.yaml').exists() or any(path.glob('*.mcap'))
    if path.is_dir() and (is_bag or not any(path.iterdir())):
        shutil.rmtree(path)
        return
    raise C.NodeConfigError(f'{path} exists and is not a bag; not overwriting it')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``recorder`` executable."""
    # stopped while it opens its bag, it still closes it: the bag of every run exists
    return C.run('recorder', lambda own: RecorderNode(own.scenario), argv,
                 build_through_signals=True)


if __name__ == '__main__':
    sys.exit(main())
