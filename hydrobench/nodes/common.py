"""Shared rclpy helpers of the bench nodes: QoS, parameters, messages, statistics, main loop.

The nodes are thin adapters over the core (plant, signals, PID, bag writer); what they
have in common lives here: the contract's QoS, reading CDR, lateness statistics, start-up
checks and a main loop that turns SIGINT/SIGTERM into an orderly stop and bad
configuration into one line and exit code 2. The plant's sensor messages, packed as CDR,
are in nodes/sensors.py.
"""

from __future__ import annotations

import argparse
import contextlib
import faulthandler
import gc
import os
import signal
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

from hydrobench.io import topics as T
from hydrobench.model.errors import HydrobenchError
from hydrobench.nodes import exit_bound
from hydrobench.nodes.dds_profile import frequent_heartbeats
from hydrobench.nodes.forked import STACKS_SIGNAL

NS = 1_000_000_000
REALTIME = 'realtime'
LOCKSTEP = 'lockstep'
CLOCK_MODES = (REALTIME, LOCKSTEP)

LOCKSTEP_DEPTH = 10_000
"""Queue depth of lockstep subscriptions: a reader may fall this many ticks behind."""

RECORDER_PROGRESS = '/bench/recorder/progress'
"""std_msgs/UInt64: ticks (joint states) the recorder has taken; lockstep flow control."""
PROGRESS_EVERY = 50
"""The recorder reports its progress every this many ticks."""
SIGNAL_AHEAD = '/bench/signal/ahead'
"""std_msgs/Float64MultiArray, lockstep closed loop: the signal's setpoints of the coming
ticks sent ahead to the plant, which publishes each on /bench/setpoint just before its
tick's state; data[0] is the first tick's index, data[1:] the values of consecutive ticks."""
AHEAD_TICKS = 500
"""Lockstep: how many ticks ahead of the plant's /clock the signal node sends its values."""

READY_POLL_S = 0.005
"""Start-up: how often a node checks its publishers' (and the plant its readers') matches,
s. Each handshake step waits for one check; at 20 ms the graph's chain of them cost
30-50 ms of the way to tick 0."""

EXIT_CONFIG = 2
EXIT_SOLVER = 3

_STAMP = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')
_F64 = struct.Struct('<d')
_F64_BE = struct.Struct('>d')
_U32 = struct.Struct('<I')
_U32_BE = struct.Struct('>I')


class NodeConfigError(HydrobenchError):
    """A node parameter is invalid; ``str()`` is the one line shown to the user."""


def bench_qos(depth: int | None = None) -> QoSProfile:
    """The contract's QoS (reliable, volatile, keep last), optionally with a deeper queue."""
    q = T.BENCH_QOS
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth or q.depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )


RECORDER_LEASE_S = 2.0
"""Liveliness lease of the recorder's progress topic: a plant waiting for a recorder whose
process died (SIGKILL) knows it after this long, not after the DDS participant's lease
(about 20 s)."""


def progress_qos() -> QoSProfile:
    """QoS of RECORDER_PROGRESS: reliable, depth 10, liveliness asserted by the recorder's
    DDS participant within RECORDER_LEASE_S."""
    from rclpy.duration import Duration
    from rclpy.qos import LivelinessPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      liveliness=LivelinessPolicy.AUTOMATIC,
                      liveliness_lease_duration=Duration(seconds=RECORDER_LEASE_S))


def period_ns(rate_hz: float) -> int:
    """Tick period in integer ns, rounded as the offline run rounds it."""
    return round(NS / rate_hz)


def cdr_stamp_ns(raw: bytes) -> int:
    """Header stamp (ns) of a serialised stamped message (the header comes first in CDR)."""
    sec, nsec = (_STAMP if raw[1] == 1 else _STAMP_BE).unpack_from(raw, 4)
    return sec * NS + nsec


def cdr_float64(raw: bytes) -> float:
    """The value of a serialised std_msgs/Float64 (NaN if the bytes are not one)."""
    if len(raw) < 12:
        return float('nan')
    return (_F64 if raw[1] == 1 else _F64_BE).unpack_from(raw, 4)[0]


def cdr_joint_first(raw: bytes, field: int) -> float | None:
    """The first value of a serialised sensor_msgs/JointState's position (``field`` 0),
    velocity (1) or effort (2) sequence; None if it is empty or the bytes are not one.

    CDR aligns each primitive to its size, counted from the end of the 4-byte
    encapsulation header; strings are a uint32 length (with the NUL) and the bytes.
    """
    try:
        little = raw[1] == 1
        u32 = _U32 if little else _U32_BE
        pos = 8  # stamp: int32 sec, uint32 nanosec
        pos += 4 + u32.unpack_from(raw, 4 + pos)[0]  # frame_id
        pos += -pos % 4
        (names,) = u32.unpack_from(raw, 4 + pos)
        pos += 4
        for _ in range(names):
            pos += -pos % 4
            pos += 4 + u32.unpack_from(raw, 4 + pos)[0]
        for index in range(field + 1):
            pos += -pos % 4
            (count,) = u32.unpack_from(raw, 4 + pos)
            pos += 4
            if index < field:
                pos += (-pos % 8 if count else 0) + 8 * count
        if not count:
            return None
        pos += -pos % 8
        return (_F64 if little else _F64_BE).unpack_from(raw, 4 + pos)[0]
    except (struct.error, IndexError):
        return None


def stamp_to_ns(stamp: Any) -> int:
    """builtin_interfaces/Time as integer ns."""
    return stamp.sec * NS + stamp.nanosec


def set_stamp(stamp: Any, t_ns: int) -> None:
    """Write ``t_ns`` into a builtin_interfaces/Time in place."""
    stamp.sec, stamp.nanosec = divmod(t_ns, NS)


DEFAULT_REALTIME_PRIORITY = 50
"""SCHED_FIFO priority the real-time plant asks for (ros2_control's default too)."""


class RealtimeScheduling:
    """SCHED_FIFO at one priority for every thread of this process (Linux).

    The executor's timer thread and the DDS receive threads wake the tick as much as the
    main thread runs it, so all of them must be real-time: ``apply()`` puts each thread not
    yet done under SCHED_FIFO and is called again to catch threads started later.
    """

    def __init__(self, priority: int) -> None:
        if not 1 <= priority <= 99:
            raise NodeConfigError(
                f'parameter realtime_priority: must be 0 or 1-99, got {priority}')
        self.priority = priority
        self.done: set[int] = set()
        self.error = ''

    def apply(self) -> int:
        """Schedule every thread not yet done; the number of threads now real-time.

        A refusal (no root or CAP_SYS_NICE) is kept in ``error`` and ends the attempts.
        """
        if self.error:
            return len(self.done)
        param = os.sched_param(self.priority)
        try:
            threads = [int(t) for t in os.listdir('/proc/self/task')]
        except OSError:
            threads = [threading.get_native_id()]
        for tid in threads:
            if tid in self.done:
                continue
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:
                continue
            except (PermissionError, OSError) as exc:
                self.error = str(exc)
                break
            self.done.add(tid)
        return len(self.done)

    def lead(self) -> int:
        """Put the calling thread one priority above the others (at most 99); its priority.

        For the thread that ticks: a DDS or executor thread of the process (or another
        process's at the same priority) keeps a core until it blocks, and the tick that
        wakes meanwhile waits for it. Call after ``apply``; a refusal is kept in ``error``.
        """
        if self.error:
            return 0
        priority = min(self.priority + 1, 99)
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (PermissionError, OSError) as exc:
            self.error = str(exc)
            return 0
        self.done.add(threading.get_native_id())
        return priority


class LatencyStats:
    """Latencies in ns, counted in histograms: the whole run and a window the caller empties.

    Bins are 1 us wide up to FINE_US, then 1 ms wide up to 1 s, then one overflow bin, so
    percentiles cost a cumulative sum over the bins up to the largest sample's (no sort, no
    allocation per sample): ``window()`` and ``total()`` take tens of us, not the
    milliseconds of a percentile over raw samples, which made the tick after them late.
    """

    FINE_US = 4096
    COARSE_BINS = 1000

    def __init__(self) -> None:
        size = self.FINE_US + self.COARSE_BINS + 1
        self._total = np.zeros(size, dtype=np.int64)
        self._window = np.zeros(size, dtype=np.int64)
        self._last = size - 1
        edges = np.arange(size, dtype=np.float64)
        coarse = edges >= self.FINE_US
        edges[coarse] = self.FINE_US + 1000.0 * (edges[coarse] - self.FINE_US)
        self._edges_us = edges
        self.count = 0
        self.window_count = 0
        self.max_ns = 0
        self.window_max_ns = 0

    def add(self, ns: int) -> None:
        """Record one latency (ns); a negative one counts as 0."""
        index = self._index(ns)
        self._total[index] += 1
        self._window[index] += 1
        self.count += 1
        self.window_count += 1
        if ns > self.max_ns:
            self.max_ns = ns
        if ns > self.window_max_ns:
            self.window_max_ns = ns

    def _index(self, ns: int) -> int:
        """The bin of a latency of ``ns``."""
        us = ns // 1000
        if us < self.FINE_US:
            return us if us > 0 else 0
        return min(self.FINE_US + (us - self.FINE_US) // 1000, self._last)

    def _percentiles(self, hist: np.ndarray, count: int, top_ns: int) -> tuple[float, float]:
        """p50 and p99 (us): the lower edge of the bin holding that share of the samples.

        Only the bins up to the largest sample's (``top_ns``) are summed: a few hundred in
        a run whose ticks are on time, not all ~5000.
        """
        cum = np.cumsum(hist[:self._index(top_ns) + 1])
        p50, p99 = np.searchsorted(cum, (0.5 * count, 0.99 * count))
        return float(self._edges_us[p50]), float(self._edges_us[p99])

    def window(self) -> tuple[int, float, float, float]:
        """Samples, p50, p99 and max (us) of the window; then the window is emptied."""
        n = self.window_count
        if n == 0:
            return 0, float('nan'), float('nan'), float('nan')
        top_ns = self.window_max_ns
        p50, p99 = self._percentiles(self._window, n, top_ns)
        self._window[:self._index(top_ns) + 1] = 0
        self.window_count = 0
        self.window_max_ns = 0
        return n, p50, p99, top_ns / 1e3

    def total(self) -> tuple[int, float, float, float]:
        """Samples, p50, p99 and max (us) of the whole run."""
        if self.count == 0:
            return 0, float('nan'), float('nan'), float('nan')
        p50, p99 = self._percentiles(self._total, self.count, self.max_ns)
        return self.count, p50, p99, self.max_ns / 1e3


def declare(node: Node, name: str, default: Any, description: str = '') -> Any:
    """Declare parameter ``name`` (overridable by -p or --params-file) and return its value.

    A float parameter also takes an integer (``-p kp:=200``); other types must match.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    numeric = isinstance(default, float)
    descriptor = ParameterDescriptor(description=description, dynamic_typing=numeric)
    try:
        param = node.declare_parameter(name, default, descriptor)
    except ParameterException as exc:
        raise NodeConfigError(f'parameter {name}: {exc}') from exc
    return checked_value(name, param.value, default)


def checked_value(name: str, value: Any, default: Any) -> Any:
    """``value`` of parameter ``name`` in the type of ``default`` (int accepted for float)."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if default is not None and type(value) is not type(default):
        raise NodeConfigError(
            f'parameter {name}: expected {type(default).__name__}, got {value!r}'
        )
    return value


def clock_mode(node: Node) -> str:
    """The ``clock_mode`` parameter, checked: 'realtime' or 'lockstep'."""
    mode = declare(node, 'clock_mode', REALTIME, "'realtime' (wall clock) or 'lockstep'")
    if mode not in CLOCK_MODES:
        raise NodeConfigError(f"parameter clock_mode: must be one of {CLOCK_MODES}, got {mode!r}")
    return mode


def load_scenario_param(node: Node, default: str) -> Any:
    """The scenario named by the ``scenario`` parameter (None if empty); ConfigError if bad."""
    path = declare(node, 'scenario', default, 'scenario YAML file (hydrobench format)')
    if not path:
        return None
    from hydrobench.config.scenario import load_scenario

    return load_scenario(path)


def steady_clock() -> Clock:
    """A steady clock for wall-time timers of nodes that run on sim time."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def matched(publishers: Sequence[Publisher], needed: int) -> bool:
    """Whether every publisher has at least ``needed`` matched subscriptions."""
    return all(p.get_subscription_count() >= needed for p in publishers)


def flush_publishers(publishers: Sequence[Publisher], timeout_s: float = 2.0) -> bool:
    """Wait (bounded) until the reliable subscribers acknowledged what was published."""
    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    acked = True
    for pub in publishers:
        left = max(0.0, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * NS))) and acked
    return acked


class BenchNode(Node):
    """A node that can end its own process (``request_stop``) and stops on SIGINT/SIGTERM.

    The main loop (``run``) spins until ``done`` completes, then calls ``finish`` while ROS
    is still up, so a node can drain queues, flush publishers or close a bag.
    """

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, **kwargs)
        self.done = Future()
        self.exit_code = 0
        self.stop_reason = ''
        self._stopping = threading.Lock()

    def request_stop(self, code: int = 0, reason: str = '') -> None:
        """End the main loop with exit status ``code`` (from any thread; the first wins)."""
        with self._stopping:
            if self.done.done():
                return
            self.exit_code = code
            self.stop_reason = reason
            self.done.set_result(code)

    def finish(self, executor: Any) -> None:
        """Last work before the node is destroyed (ROS still running); default nothing."""
        del executor


def _process_age() -> float:
    """Seconds since this process started (Linux /proc; 0 elsewhere)."""
    try:
        ticks = int(open('/proc/self/stat').read().rsplit(')', 1)[1].split()[19])
        uptime = float(open('/proc/uptime').read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0
    return max(0.0, uptime - ticks / os.sysconf('SC_CLK_TCK'))


def node_arguments(prog: str, argv: Sequence[str] | None) -> tuple[argparse.Namespace, list[str]]:
    """Split ``argv`` into this node's own options and the ROS arguments for rclpy.init."""
    full = list(sys.argv if argv is None else [prog, *argv])
    parser = argparse.ArgumentParser(
        prog=prog,
        description=f'hydrobench {prog} node; parameters with --ros-args -p NAME:=VALUE '
        'or --params-file FILE (docs/interface.md).',
    )
    parser.add_argument('scenario', nargs='?', default='', help='scenario YAML (default '
                        'for the scenario parameter)')
    own = parser.parse_args(remove_ros_args(full)[1:])
    return own, full


def run(prog: str, make: Callable[[argparse.Namespace], BenchNode],
        argv: Sequence[str] | None = None, *, build_through_signals: bool = False) -> int:
    """Run one node in the foreground until it ends itself, SIGINT or SIGTERM; exit status.

    Configuration errors print ``prog: error: ...`` and give EXIT_CONFIG, no traceback.
    The process's writers heartbeat every 20 ms (nodes/dds_profile.py). With
    ``build_through_signals`` a SIGINT/SIGTERM during the node's build stops it once built
    (the recorder: its bag then exists and is closed), else it ends the process at once.
    """
    # a node that does not stop when asked gets SIGUSR1 from the launcher before SIGKILL:
    # its threads' stacks go to its log, which says where it hung
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    # SIGINT and SIGTERM stay ignored after it: the process exits next, and a stop that
    # comes then (the launcher stopping the others when a peer died) must not turn the
    # node's status into a death by SIGINT (Python's own handler, restored here, once gave
    # a plant that had finished status 130)
    with frequent_heartbeats(), deferred_signals(
            build_through_signals, leave=None if build_through_signals else prog,
            after=signal.SIG_IGN) as caught:
        return _run_node(prog, make, argv, caught if build_through_signals else None)


@contextlib.contextmanager
def deferred_signals(active: bool = True, leave: str | None = None,
                     after: Any = None) -> Iterator[list[int]]:
    """Inside the block SIGINT and SIGTERM are only noted (their numbers in the list
    yielded), not acted on; after it both get ``after`` (a handler, SIG_IGN, SIG_DFL), or
    by default the handlers before again. Main thread only (elsewhere, or neither
    ``active`` nor ``leave``, nothing changes).

    With ``leave`` (the node's name) instead, a signal ends the process at once, status 0,
    with a line saying so: for a node still starting (``spinning`` takes over once it is
    built), which has nothing to finish yet. A KeyboardInterrupt raised anywhere in rclpy's
    or DDS's start-up had left a lock held, and the node hung until it was killed.
    """
    caught: list[int] = []
    if not (active or leave) or threading.current_thread() is not threading.main_thread():
        yield caught
        return

    def note(signum: int, frame: object) -> None:
        del frame
        if leave is not None:
            print(f'{leave}: {signal.Signals(signum).name} while starting: nothing to finish',
                  file=sys.stderr, flush=True)
            os._exit(0)
        caught.append(signum)

    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield caught
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if after is None else after)


def _run_node(prog: str, make: Callable[[argparse.Namespace], BenchNode],
              argv: Sequence[str] | None, caught: list[int] | None = None) -> int:
    """``run``'s work; ``caught``: the signals noted since the process's start while they
    are deferred (None: not deferred)."""
    own, full = node_arguments(prog, argv)
    started = time.monotonic() - _process_age()
    from hydrobench.config.errors import ConfigError

    try:
        rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl reports bad --ros-args as a bare RCLError
        print(f'{prog}: error: bad ROS arguments: {exc}', file=sys.stderr)
        return EXIT_CONFIG
    node: BenchNode | None = None
    executor: Any = None
    status = 1  # an exception out of the node
    try:
        try:
            node = make(own)
        except (ConfigError, HydrobenchError, ValueError) as exc:
            print(f'{prog}: error: {exc}', file=sys.stderr)
            status = EXIT_CONFIG
            return status
        except KeyboardInterrupt:  # SIGINT before the node was up: nothing to finish
            status = 0
            return status
        executor = spinning([node], node)
        if caught:  # stopped while it was built: finish it now (no tick went by)
            node.request_stop(0, signal.Signals(caught[0]).name)
        while not node.done.done():
            # a finite timeout: without one this executor busy-waits
            executor.spin_until_future_complete(node.done, timeout_sec=SPIN_TIMEOUT_S)
        node.finish(executor)
        node.get_logger().info(f'exit: {time.process_time():.2f} s CPU, '
                               f'{time.monotonic() - started:.2f} s since the process began')
        status = node.exit_code
        return status
    finally:
        # the node's work is done (its bag closed): a stop that comes now changes nothing,
        # and must not turn the exit status into a death by SIGINT
        release_signals(signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        # the executor first, while its node lives (rclpy's order: executor, node, context);
        # now and then the node's destruction still never returned (exit_bound.py): the
        # process then exits with its status once the bound has passed
        with exit_bound.bounded(status):
            if executor is not None:
                executor.shutdown(timeout_sec=1.0)
                executor = None
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()


def spinning(nodes: Sequence[BenchNode], stop_node: BenchNode) -> Any:
    """An events executor holding ``nodes``, SIGINT/SIGTERM asking ``stop_node`` to stop.

    Python runs a signal's handler in the main thread between bytecodes, which, while the
    executor waits in C++, is only when it returns. So the signals are relayed too: their
    numbers go to a pipe (``signal.set_wakeup_fd``), and a thread blocked on it asks
    ``stop_node`` to stop at once, which ends the executor's wait; the main loop need not
    return every 0.1 s to look (SPIN_TIMEOUT_S). ``release_signals`` undoes it.

    Everything built so far (modules, compiled kernels, the nodes) lives for the whole run:
    it is kept out of the collector's sweeps, whose full passes over it took milliseconds
    and made 1 kHz ticks late.
    """
    def stop(signum: int) -> None:
        stop_node.request_stop(0, signal.Signals(signum).name)

    def on_signal(signum: int, frame: object) -> None:
        del frame
        stop(signum)

    # first: a SIGINT during the set-up below is then a stop, not a KeyboardInterrupt
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    _relay_signals_to(stop)
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    gc.collect()
    gc.freeze()
    return executor


SPIN_TIMEOUT_S = 2.0
"""The main loop's executor returns at least this often to check its node's end, s.
Each return and re-entry held the interpreter lock 0.13-0.19 ms in the real-time plant;
at 0.1 s (before signals were relayed), whenever that fell on a tick's deadline the tick
waited as long: bursts of ticks 0.1 s apart, 0.13-0.19 ms late."""

_relay: dict[str, Any] = {}
"""The signal relay of this process's main loop: 'write' (the pipe's write end, named to
``signal.set_wakeup_fd``) and 'stop' (what a relayed signal calls)."""


def _relay_signals_to(stop: Callable[[int], None]) -> None:
    """Relay SIGINT and SIGTERM to ``stop`` from a thread of their own (see spinning).
    Only the main thread may set the wake-up pipe; elsewhere nothing is relayed."""
    _relay['stop'] = stop
    if 'write' in _relay or threading.current_thread() is not threading.main_thread():
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    _relay['write'] = write_fd
    threading.Thread(target=_relay_loop, args=(read_fd,), name='signal-relay',
                     daemon=True).start()


def _relay_loop(read_fd: int) -> None:
    """Thread: each signal number CPython's handler writes to the pipe, to the relay's
    ``stop``; ends when the write end is closed."""
    try:
        while data := os.read(read_fd, 64):
            stop = _relay.get('stop')
            for signum in data:
                if stop is not None and signum in (signal.SIGINT, signal.SIGTERM):
                    stop(signum)
    finally:
        os.close(read_fd)


def release_signals(sigint: Any = signal.SIG_DFL) -> None:
    """Undo ``spinning``'s signal set-up: SIGINT to ``sigint``, SIGTERM to the default, no
    wake-up pipe (its relay thread ends)."""
    signal.signal(signal.SIGINT, sigint)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _relay.pop('stop', None)
    write_fd = _relay.pop('write', None)
    if write_fd is not None:
        signal.set_wakeup_fd(-1)
        os.close(write_fd)


BURST_GAP_NS = NS
"""A rejection or clamp after this long without one starts a new burst (logged again)."""


class Burst:
    """Counts events and says when one starts a new burst (for once-per-burst logging)."""

    def __init__(self) -> None:
        self.count = 0
        self.in_burst = 0
        self._last = -(1 << 62)

    def hit(self, now_ns: int) -> bool:
        """Count one event at ``now_ns``; True if it starts a burst."""
        self.count += 1
        new = now_ns - self._last > BURST_GAP_NS
        self._last = now_ns
        self.in_burst = 1 if new else self.in_burst + 1
        return new


def make_faults(text: str, seed: int) -> Any:
    """The fault injector of the ``faults`` parameter (None without faults)."""
    if not text.strip():
        return None
    import json

    from hydrobench.simulation.faults import FaultError, FaultInjector, faults_from_config

    try:
        items = json.loads(text)
        if not isinstance(items, list):
            raise ValueError('not a list')
        return FaultInjector(faults_from_config(items), seed=int(seed))
    except (ValueError, FaultError) as exc:
        raise NodeConfigError(f'parameter faults: {exc}') from None


def bench_config(scenario: Any, bench_file: str) -> dict[str, Any]:
    """The SI bench of the scenario, or of the bench file when there is no scenario."""
    if scenario is not None:
        return scenario.bench
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    return load(bench_file, BENCH)


def make_plant(scenario: Any, bench: dict[str, Any]) -> Any:
    """The scenario's plant (as the offline run builds it), or an open-loop plant of
    ``bench`` (``bench_config``)."""
    from hydrobench.simulation.offline import make_plant
    from hydrobench.simulation.plant import Plant

    if scenario is not None:
        return make_plant(scenario)
    return Plant(bench)
