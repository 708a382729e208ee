"""The plant node's command handling, in process: filter, watchdog, lockstep, diagnostics.

No graph is started: the node's publishers are stubbed and its callbacks are called directly,
real time with a controlled monotonic clock.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = pytest.mark.ros

SCENARIO = Path(__file__).resolve().parents[1] / 'config' / 'scenarios' / 'open_loop_step.yaml'
NS = 1_000_000_000
MS = 1_000_000


def cdr(value: float) -> bytes:
    """A serialised std_msgs/Float64 (little-endian CDR)."""
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


class FakeTime:
    """Stands in for the plant module's ``time``: monotonic_ns is what the test sets."""

    def __init__(self) -> None:
        self.ns = 1000 * NS

    def monotonic_ns(self) -> int:
        return self.ns

    def time_ns(self) -> int:
        return time.time_ns()

    def monotonic(self) -> float:
        return time.monotonic()

    def process_time(self) -> float:
        return time.process_time()


class Log:
    """Records what the node logs: (level, message)."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def _at(self, level: str) -> Callable[..., None]:
        return lambda msg, *args, **kwargs: self.lines.append((level, str(msg)))

    def __getattr__(self, name: str) -> Callable[..., None]:
        return self._at({'warning': 'warn'}.get(name, name))

    def count(self, level: str, text: str) -> int:
        return sum(1 for lv, msg in self.lines if lv == level and text in msg)


@contextmanager
def plant_node(*params: str) -> Iterator[Any]:
    """A PlantNode for the step scenario with ``-p`` ``params``, publishers stubbed.

    The node gets ``.log`` (a Log), ``.published`` (tick stamps), ``.clocks`` (/clock
    messages), ``.diags`` (DiagnosticArrays) and ``.applied`` ((tick, command) of every
    advance of the model).
    """
    import rclpy

    from hydrobench.nodes.plant import PlantNode

    args = ['plant', '--ros-args', '-p', f'scenario:={SCENARIO}', '-p', 'realtime_priority:=0']
    for p in params:
        args += ['-p', p]
    rclpy.init(args=args)
    try:
        node = PlantNode()
        node.log = Log()
        node.get_logger = lambda: node.log
        node.published, node.clocks, node.diags, node.applied = [], [], [], []
        node.sensors.publish = lambda sample, t_ns: node.published.append(t_ns)
        node.clock_pub.publish = node.clocks.append
        node.diag_pub.publish = node.diags.append
        advance = node._advance_to

        def recording_advance(k: int, command: float) -> bool:
            node.applied.append((k - 1, command))
            return advance(k, command)

        node._advance_to = recording_advance
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeTime:
    """The plant node's monotonic clock (its modules' ``time``), set by the test."""
    pytest.importorskip('rclpy')
    from hydrobench.nodes import plant, plant_realtime

    fake = FakeTime()
    monkeypatch.setattr(plant, 'time', fake)
    monkeypatch.setattr(plant_realtime, 'time', fake)
    return fake


def tick_info(expected_ns: int) -> tuple[int, int]:
    """(due, woken) ROS times of a tick that woke on time."""
    return expected_ns, expected_ns


def diag_status(node: Any) -> tuple[Any, dict[str, str]]:
    """Publish /diagnostics once; its status and key -> value."""
    before = len(node.diags)
    node._publish_diagnostics()
    assert len(node.diags) == before + 1
    (status,) = node.diags[-1].status
    return status, {kv.key: kv.value for kv in status.values}


def test_non_finite_commands_rejected_and_logged_once_per_burst(
        ros_env: dict[str, str], clock: FakeTime) -> None:
    pytest.importorskip('rclpy')
    from hydrobench.nodes.plant import BURST_GAP_NS

    with plant_node('clock_mode:=realtime') as node:
        node._on_command(cdr(3.0))
        for bad in (math.nan, math.inf, -math.inf):
            clock.ns += MS
            node._on_command(cdr(bad))
        assert node.rejected.count == 3
        assert node.good_command == 3.0
        assert node.log.count('warn', 'rejecting non-finite') == 1
        # a tick scheduled now applies the last finite command, not NaN/Inf
        t0 = time.time_ns()
        node._tick(*tick_info(t0))
        assert node.applied == [(0, 3.0)]
        assert node.plant.command == 3.0
        assert node.published == [t0]

        # 1000 NaNs 1 ms apart: one burst (it lasts 1 s, but no gap is longer than 1 s)
        clock.ns += 2 * BURST_GAP_NS
        for _ in range(1000):
            clock.ns += MS
            node._on_command(cdr(math.nan))
        assert node.rejected.count == 1003
        assert node.log.count('warn', 'rejecting non-finite') == 2
        # after more than BURST_GAP_NS of quiet a NaN starts a new burst: logged again
        clock.ns += BURST_GAP_NS + 1
        node._on_command(cdr(math.nan))
        assert node.rejected.count == 1004
        assert node.log.count('warn', 'rejecting non-finite') == 3
        assert node.good_command == 3.0
        assert node.received == 1005
        assert node.clamped.count == 0


def test_out_of_range_commands_clamped_and_counted(
        ros_env: dict[str, str], clock: FakeTime) -> None:
    pytest.importorskip('rclpy')
    with plant_node('clock_mode:=realtime') as node:
        node._on_command(cdr(1e9))
        assert node.good_command == 10.0
        clock.ns += MS
        node._on_command(cdr(-11.0))
        assert node.good_command == -10.0
        clock.ns += MS
        node._on_command(cdr(10.0))  # the limit itself is taken as it is
        clock.ns += MS
        node._on_command(cdr(-11.0))
        assert node.clamped.count == 3
        assert node.log.count('warn', 'clamping') == 1  # one burst
        # a rejected command holds the clamped value
        clock.ns += MS
        node._on_command(cdr(math.nan))
        assert node.good_command == -10.0
        node._tick(*tick_info(time.time_ns()))
        assert node.applied == [(0, -10.0)]
        assert node.plant.command == -10.0

        sent = [1e9, -11.0, 10.0, -11.0, math.nan, 0.5, math.inf, -3.0]
        clock.ns += MS
        for value in sent[5:]:
            node._on_command(cdr(value))
        accepted = sum(1 for v in sent if math.isfinite(v))
        assert node.received == len(sent)
        assert node.received == accepted + node.rejected.count
        assert node.rejected.count == 2
        assert node.clamped.count == 3
        assert node.good_command == -3.0


def test_watchdog_real_time_counts_silence_from_the_arrival(
        ros_env: dict[str, str], clock: FakeTime) -> None:
    """Real time: silence counts from a finite command's DDS arrival to each tick's
    scheduled time, so the watchdog trips at the first tick due more than the timeout
    after the arrival (within one tick of it), however late the tick thread takes it."""
    pytest.importorskip('rclpy')
    with plant_node('clock_mode:=realtime', 'watchdog_timeout:=0.1') as node:
        timeout, period = node.watchdog_ns, node.period_ns
        assert (timeout, period) == (100 * MS, MS)
        t0 = time.time_ns()

        def tick(j: int, late_ns: int = 0) -> None:
            node._tick(t0 + j * period, t0 + j * period + late_ns)

        node._on_command(cdr(2.0), t0 - 300_000)  # arrived 0.3 ms before tick 0
        for j in range(100):  # tick 99 is due 99.3 ms after the arrival: not yet
            tick(j)
        assert not node.watchdog_tripped
        assert node.applied[-1] == (99, 2.0)
        tick(100)  # due 100.3 ms after it: the first tick past the timeout
        assert node.watchdog_tripped and node.watchdog_trips == 1
        assert node.applied[-1] == (100, 0.0)
        assert node.watchdog_silence_ns == 100 * MS + 300_000
        assert node.log.count('warn', 'no valve command') == 1

        # a command arriving between ticks 120 and 121, taken at once by a late tick 101:
        # the ticks due before its arrival still apply 0 V, one trip for the silence
        node._on_command(cdr(4.0), t0 + 120 * MS + 500_000)
        tick(101, late_ns=19 * MS)
        for j in range(102, 121):
            tick(j)
        assert node.applied[-20:] == [(j, 0.0) for j in range(101, 121)]
        assert node.watchdog_tripped and node.watchdog_trips == 1
        tick(121)
        assert not node.watchdog_tripped
        assert node.log.count('info', 'valve commands are back') == 1
        assert node.applied[-1] == (121, 4.0)

        # the next silence: 100 ms after 120.5 ms is tick 220.5, so tick 221 trips, also
        # when the tick thread wakes 30 ms late for it
        for j in range(122, 221):
            tick(j)
        assert not node.watchdog_tripped and node.applied[-1] == (220, 4.0)
        tick(221, late_ns=30 * MS)
        assert node.watchdog_tripped and node.watchdog_trips == 2
        assert node.watchdog_silence_ns == 100 * MS + 500_000
        assert node.applied[-1] == (221, 0.0)



def test_ticks_skipped_after_a_stall_keep_the_watchdog_and_the_arrivals(
        ros_env: dict[str, str], clock: FakeTime) -> None:
    """A stall longer than CATCH_UP ticks: the ticks left out are integrated without being
    published, each under the command it would have applied. The watchdog trips inside the
    stall at the first tick due more than the timeout after the last arrival, and a
    command that arrived during the stall applies from its first tick on; a tick-by-tick
    twin of the plant, fed the same commands, ends in the same state."""
    pytest.importorskip('rclpy')
    from hydrobench.config.scenario import load_scenario
    from hydrobench.nodes.plant_realtime import CATCH_UP
    from hydrobench.simulation.offline import make_plant

    twin = make_plant(load_scenario(SCENARIO))
    with plant_node('clock_mode:=realtime', 'watchdog_timeout:=0.1') as node:
        period = node.period_ns
        assert np.array_equal(node.plant.state, twin.state)
        t0 = time.time_ns()
        node._on_command(cdr(2.0), t0 - 300_000)     # 0.3 ms before tick 0
        node._on_command(cdr(-3.0), t0 + 250 * MS + 400_000)  # inside the stall
        for j in range(51):
            node._tick(t0 + j * period, t0 + j * period)
        woke = 400                                    # the thread sleeps through 51..399
        node._tick(t0 + woke * period, t0 + woke * period)
        assert node.ticks_skipped == woke - CATCH_UP - 51
        # tick 100 is due 100.3 ms after the first arrival: 0 V from there until tick 251,
        # the first due after the second; tick 351, due 100.6 ms after that, trips again
        assert node.watchdog_trips == 2
        assert node.watchdog_silence_ns == 100 * MS + 600_000
        assert node.log.count('warn', 'no valve command') == 2
        expected = [2.0 if j < 100 else 0.0 if j < 251 else -3.0 if j < 351 else 0.0
                    for j in range(woke + 1)]
        for j, command in enumerate(expected):
            twin.advance((j + 1) * period / 1e9, command)
        assert node.plant.time == pytest.approx(twin.time)
        assert np.allclose(node.plant.state, twin.state, rtol=1e-9, atol=1e-9)
        published = {(stamp - t0) // period for stamp in node.published}
        assert published == set(range(51)) | set(range(woke - CATCH_UP, woke + 1))

def test_watchdog_lockstep_counts_sim_time(ros_env: dict[str, str]) -> None:
    pytest.importorskip('rclpy')
    with plant_node('clock_mode:=lockstep', 'watchdog_timeout:=0.1') as node:
        assert node.period_ns == MS
        node._start()
        assert node.waiting and node.k == 0
        for _ in range(5):
            node._on_command(cdr(1.5))
        assert node.k == 5 and node.last_command_tick == 4
        assert node.applied == [(j, 1.5) for j in range(5)]
        wall = time.monotonic_ns()  # lockstep ignores the time it is given
        # ticks 5..104: at most 100 ms of sim time since the command of tick 4, however
        # much wall time passes
        for j in range(5, 105):
            assert node.k == j
            assert node._held_command(wall + 3600 * NS) == 1.5, j
            assert not node.watchdog_tripped
            node.waiting = True
            node._lockstep_advance(node._held_command(wall + 3600 * NS))
        # tick 105: 101 ms of sim time, no wall time at all
        assert node.k == 105
        assert node._held_command(wall) == 0.0
        assert node.watchdog_tripped
        assert node.watchdog_trips == 1
        assert node.watchdog_silence_ns == 101 * MS
        node._lockstep_advance(node._held_command(wall))
        assert node.applied[-1] == (105, 0.0)
        assert node.watchdog_trips == 1
        # a command ends it
        node._on_command(cdr(-1.0))
        assert not node.watchdog_tripped
        assert node.applied[-1] == (106, -1.0)


def test_lockstep_missing_commands_run_free(ros_env: dict[str, str]) -> None:
    pytest.importorskip('rclpy')
    from diagnostic_msgs.msg import DiagnosticStatus

    with plant_node('clock_mode:=lockstep', 'watchdog_timeout:=0.1') as node:
        node._start()
        assert node.clocks and node.published == [0]
        for _ in range(3):
            node._on_command(cdr(2.5))
        assert node.k == 3 and node.waiting
        assert node.published == [0, MS, 2 * MS, 3 * MS]

        # within lockstep_timeout (1 s of wall time) the plant keeps waiting
        node._lockstep_check()
        assert node.k == 3 and node.waiting and not node.free_running
        assert node.missing == 0

        # the command of tick 3 does not come in time: free running
        node.wait_since_ns -= 2 * node.lockstep_timeout_ns
        node._lockstep_check()
        assert node.free_running and not node.waiting
        assert node.log.count('warn', 'no command for tick 3') == 1
        for _ in range(2000):  # bounded: each check runs ticks for at most 4 ms
            if node.k >= 3 + 120:
                break
            node._lockstep_check()
        k = node.k
        assert k >= 3 + 120
        assert node.missing == k - 3  # one per tick advanced without a command
        assert node.published == [j * MS for j in range(k + 1)]
        # the last command is held until the watchdog (100 ms of sim time since the
        # command of tick 2) puts the valve to 0 V at tick 103
        free = node.applied[3:]
        assert free == [(j, 2.5 if j - 2 <= 100 else 0.0) for j in range(3, k)]
        assert node.plant.command == 0.0
        assert node.watchdog_tripped and node.watchdog_trips == 1
        status, values = diag_status(node)
        assert status.level == DiagnosticStatus.WARN
        assert values['commands_missing'] == str(k - 3)
        assert values['watchdog'] == 'tripped'

        # a command comes again: free running ends, the plant waits per tick again
        node._on_command(cdr(-0.5))
        assert not node.free_running
        assert not node.watchdog_tripped
        assert node.k == k + 1 and node.waiting
        assert node.applied[-1] == (k, -0.5)
        assert node.plant.command == -0.5
        node._lockstep_check()
        assert node.k == k + 1 and node.missing == k - 3
        node._on_command(cdr(-0.25))
        assert node.k == k + 2 and node.applied[-1] == (k + 1, -0.25)
        assert node.missing == k - 3
        status, values = diag_status(node)
        assert status.level == DiagnosticStatus.OK
        assert values['watchdog'] == 'ok'
        assert values['commands_missing'] == str(k - 3)
        assert values['clock_mode'] == 'lockstep'
        assert values['tick'] == str(k + 2)


DOCUMENTED_KEYS = [
    'clock_mode', 'started', 'tick', 'sim_time_s', 'tick_rate_hz', 'ticks_window',
    'lateness_p50_us', 'lateness_p99_us', 'lateness_max_us', 'lateness_samples',
    'ticks_late_window', 'ticks_late_total', 'ticks_skipped_total', 'ticks_caught_up_total',
    'lateness_total_samples', 'lateness_total_p50_us', 'lateness_total_p99_us',
    'lateness_total_max_us', 'round_trip_p50_us', 'round_trip_p99_us', 'round_trip_max_us',
    'round_trip_samples', 'round_trip_total_p50_us', 'round_trip_total_p99_us',
    'commands_received', 'commands_rejected', 'commands_clamped', 'commands_missing',
    'command_applied_v', 'watchdog', 'watchdog_trips', 'watchdog_tripped_after_s', 'solver',
    'cpu_percent', 'realtime_threads',
]
"""The keys docs/interface.md lists under '/diagnostics of the plant'."""


def test_diagnostics_report_the_counters(ros_env: dict[str, str], clock: FakeTime) -> None:
    pytest.importorskip('rclpy')
    from diagnostic_msgs.msg import DiagnosticStatus

    with plant_node('clock_mode:=realtime', 'watchdog_timeout:=0.1') as node:
        for value in (1.0, math.nan, 12.0, -math.inf, 0.75, -20.0):
            clock.ns += MS
            node._on_command(cdr(value))
        node.started = True  # as _start does, without starting the tick thread
        node._tick(*tick_info(time.time_ns()))
        status, values = diag_status(node)
        assert status.name == 'hydrobench: plant'
        assert sorted(values) == sorted(DOCUMENTED_KEYS)
        assert values['clock_mode'] == 'realtime'
        assert values['commands_received'] == '6'
        assert values['commands_rejected'] == '2'
        assert values['commands_clamped'] == '2'
        assert values['commands_missing'] == '0'
        assert float(values['command_applied_v']) == -10.0
        assert values['watchdog'] == 'ok'
        assert values['watchdog_trips'] == '0'
        assert values['solver'] == 'ok'
        assert values['realtime_threads'] == '0'
        # rejected commands in the last period: WARN
        assert status.level == DiagnosticStatus.WARN
        # none since: OK
        status, values = diag_status(node)
        assert status.level == DiagnosticStatus.OK
        assert values['commands_rejected'] == '2'

        node._held_command(node.last_arrival_ns + node.watchdog_ns + 5 * MS)
        status, values = diag_status(node)
        assert status.level == DiagnosticStatus.WARN
        assert values['watchdog'] == 'tripped'
        assert values['watchdog_trips'] == '1'
        assert values['watchdog_tripped_after_s'] == '0.1050'

        clock.ns += 200 * MS
        node._on_command(cdr(0.0), node.t0_ns + MS // 2)
        node._tick(*tick_info(node.t0_ns + node.period_ns))  # the tick due after it
        status, values = diag_status(node)
        assert status.level == DiagnosticStatus.OK
        assert values['watchdog'] == 'ok'
        assert values['watchdog_trips'] == '1'
        assert values['commands_received'] == '7'


def test_rejected_commands_do_not_feed_the_watchdog(
        ros_env: dict[str, str], clock: FakeTime) -> None:
    """A controller that sends only NaN is as good as a dead one: the watchdog trips at the
    timeout after the last finite command's arrival, and a NaN after the trip holds 0 V,
    not the command from before the silence."""
    pytest.importorskip('rclpy')
    with plant_node('clock_mode:=realtime', 'watchdog_timeout:=0.1') as node:
        t0 = time.time_ns()

        def tick(j: int) -> None:
            node._tick(*tick_info(t0 + j * node.period_ns))

        node._on_command(cdr(2.5), t0 - MS)
        for step in range(150):  # 150 ms of NaN, one per ms
            clock.ns += MS
            node._on_command(cdr(math.nan), t0 + step * MS)
        for j in range(100):
            tick(j)
        assert not node.watchdog_tripped and node.applied[-1] == (99, 2.5)
        tick(100)  # due 101 ms after the last finite command
        assert node.watchdog_tripped and node.watchdog_trips == 1
        assert node.watchdog_silence_ns == 101 * MS
        for j in range(101, 151):
            tick(j)
        assert node.applied[-51:] == [(j, 0.0) for j in range(100, 151)]
        clock.ns += MS
        node._on_command(cdr(math.nan), t0 + 150 * MS + MS // 2)
        tick(151)
        assert node.watchdog_tripped  # still: a NaN does not bring commands back
        assert node.applied[-1] == (151, 0.0) and node.good_command == 0.0
        node._on_command(cdr(-1.0), t0 + 151 * MS + MS // 2)
        tick(152)
        assert not node.watchdog_tripped
        assert node.applied[-1] == (152, -1.0)


def test_bench_only_plant_runs_until_stopped(ros_env: dict[str, str]) -> None:
    """Without a scenario the plant takes the bench file: open loop at 1 kHz, no end."""
    pytest.importorskip('rclpy')
    import rclpy

    from hydrobench.nodes.plant import PlantNode

    bench = Path(__file__).resolve().parents[1] / 'config' / 'bench.yaml'
    rclpy.init(args=['plant', '--ros-args', '-p', f'bench:={bench}',
                     '-p', 'realtime_priority:=0'])
    try:
        node = PlantNode()
        assert node.plant.actuator == 'cylinder'
        assert node.period_ns == 1_000_000 and node.final_tick == -1
        assert node.plant.command == 0.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_tick_thread_hands_the_end_of_the_run_to_the_executor(
        ros_env: dict[str, str]) -> None:
    """The real-time tick thread only asks for the end (scenario done, solver failure); the
    executor's thread ends the run, where timers may be made and the exit code is set."""
    import threading

    pytest.importorskip('rclpy')
    with plant_node('clock_mode:=realtime') as node:
        from_tick = threading.Thread(target=node._complete)
        from_tick.start()
        from_tick.join()
        assert node.end_request == 'done' and not node.finished
        node._realtime_check()
        assert node.finished and node.linger_timer is not None
        assert node.log.count('info', 'scenario done') == 1
    with plant_node('clock_mode:=realtime') as node:
        failure = RuntimeError('step size underflow at t = 1.2 s')
        from_tick = threading.Thread(target=node._solver_failed, args=(failure,))
        from_tick.start()
        from_tick.join()
        assert node.end_request is failure and node.solver_error == ''
        node._realtime_check()
        assert node.finished and node.exit_code == 3
        assert node.solver_error == str(failure)
        assert node.diags[-1].status[0].message == 'solver failed'


def test_real_time_commands_are_taken_by_the_tick_with_their_arrival_times(
        ros_env: dict[str, str]) -> None:
    """Real time: commands go to the tick thread's reader, not the executor, and a tick
    applies those DDS had received by its scheduled time, not the ones after."""
    pytest.importorskip('rclpy')
    import rclpy
    from std_msgs.msg import Float64

    from hydrobench.nodes.common import bench_qos

    # 0.1 s pass between the first command's arrival and the tick it is for: a watchdog
    # timeout well beyond that keeps this about which commands a tick takes
    with plant_node('clock_mode:=realtime', 'watchdog_timeout:=2.0') as node:
        assert node.command_reader is not None
        assert node.command_sub not in node.subscriptions  # no executor hands them over
        sender = rclpy.create_node('command_sender')
        pub = sender.create_publisher(Float64, '/bench/valve/command', bench_qos(1000))
        deadline = time.monotonic() + 10.0
        while node.command_sub.get_publisher_count() < 1 or pub.get_subscription_count() < 1:
            assert time.monotonic() < deadline, 'no match'
            time.sleep(0.01)
        pub.publish(Float64(data=2.5))
        time.sleep(0.1)
        t_due = time.time_ns()  # tick 0 is due here: after 2.5 arrived, before -1.0 is sent
        pub.publish(Float64(data=-1.0))
        time.sleep(0.1)
        node._tick(t_due, t_due)
        assert node.applied == [(0, 2.5)]
        assert node.received == 2  # both taken; -1.0 waits for a tick due after its arrival
        later = t_due + 15 * node.period_ns  # -1.0 was received within 15 ms of t_due
        node._tick(later, later)
        assert node.applied[-1] == (15, -1.0)
        sender.destroy_node()
