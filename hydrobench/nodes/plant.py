"""The plant node: the bench model ticking in real time or in lockstep with its controller.

Each tick publishes the sensors at the tick's time (spool, flows, pressures, joint state:
the topics and units of the offline run) and then advances the model one period, with
model sub-steps inside, holding the latest valve command (zero-order hold).

* Real time (nodes/plant_realtime.py): a tick thread sleeps to each tick's deadline on
  the monotonic clock and runs the tick itself, so a tick costs one wake-up, not the
  executor's timer thread waking the spinning thread; the lateness of every tick
  (wake-up less deadline) is measured; the tick thread takes the valve commands too.
  Stamps are the tick's scheduled ROS time. What keeps ticks on time, each measured
  (benchmarks/bench_realtime.py, per-tick traces of wake-up, GIL wait and tick work):
  the process's Fast DDS writers heartbeat every 20 ms (nodes/dds_profile.py; with the
  default 3 s, an acknowledgement of ~680 joint states at once stalled a publish 1-2.7 ms
  every 682 ticks: those were the late ticks); with ``realtime_priority`` every thread is
  SCHED_FIFO, set up before the first deadline, and the tick thread one priority above
  the rest (DDS threads at the same priority kept it from a core); the diagnostics run in
  a tick's slack. Not needed, as measured: a shorter GIL switch interval (a woken tick
  waits for the GIL under 0.17 ms at p99.9, bounded by the executor's short callbacks,
  not by the 5 ms interval; 0.2 ms changed nothing) and more garbage-collector settings
  (``spinning`` freezes the start-up's objects; no collection ran in 20 s runs).
* Lockstep: the plant owns /clock. Tick k publishes /clock = t_k, in closed loop the tick's
  setpoint (the signal node sends its values ahead on SIGNAL_AHEAD), then the state at t_k;
  it waits (bounded, wall time) for the k-th command received, then advances. The setpoint
  of tick k thus reaches every reader before the state of tick k and after command k-1.
  A command that does not come is counted missing; the plant then holds the last command
  and runs on without waiting until commands return. Stamps are sim time from 0, so the
  bag equals the offline run's.

Commands that are NaN/Inf are rejected (last good value held), those beyond the valve's
+-10 V clamped; both are counted. A watchdog puts the valve to 0 V when no finite command
came for ``watchdog_timeout``. /diagnostics reports all of it once a second.
"""

from __future__ import annotations

import collections
import math
import sys
import threading
import time
from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64, Float64MultiArray, UInt64

from hydrobench.io import topics as T
from hydrobench.nodes import bulk as B
from hydrobench.nodes import common as C
from hydrobench.nodes import plant_prompt as P
from hydrobench.nodes import sensors as M
from hydrobench.nodes.foxglove_view import declare_live_view
from hydrobench.nodes.plant_diagnostics import PlantDiagnostics
from hydrobench.nodes.plant_realtime import PlantRealtime

COMMAND_LIMIT_V = 10.0
BURST_GAP_NS = C.BURST_GAP_NS
RECORDER_TIMEOUT_NS = 10 * C.NS
"""Lockstep: stop waiting for a recorder that reported no progress for this long."""
READY_SETTLE_NS = 10_000_000
"""Tick 0 waits until the graph has been connected this long (two more checks): the other
side of a match may lag ours by a moment, and a first sample a reader takes before it
matched our writer is dropped and sent again at the next heartbeat (20 ms,
nodes/dds_profile.py). Was 50 ms, all of it on the way to tick 0."""


def filter_command(value: float, held: float) -> tuple[float, str]:
    """The valve command (V) to apply for a received ``value``, and the verdict: 'ok';
    'rejected' (NaN or +-Inf: ``held``, the last good command, stays); 'clamped' (beyond
    +-COMMAND_LIMIT_V: the limit of its sign)."""
    if not math.isfinite(value):
        return held, 'rejected'
    if value > COMMAND_LIMIT_V or value < -COMMAND_LIMIT_V:
        return (COMMAND_LIMIT_V if value > 0 else -COMMAND_LIMIT_V), 'clamped'
    return value, 'ok'


def ahead_problem(first: float, expected: int, final_tick: int) -> str:
    """Why a block of setpoints said to start at tick ``first`` (data[0] of a SIGNAL_AHEAD
    message, a float) cannot be taken when tick ``expected`` is the next one wanted; '' if
    it can: a whole tick from 0 to the run's last tick + 1 (``final_tick`` -1: a run
    without end, then at most AHEAD_TICKS beyond ``expected``, the gap being held over)."""
    if not math.isfinite(first) or first != int(first):
        return f'first tick {first!r} is not a whole number'
    if first < 0:
        return f'first tick {first:.0f} is negative'
    last = final_tick + 1 if final_tick >= 0 else expected + C.AHEAD_TICKS
    if first > last:
        return f'first tick {first:.0f} is beyond tick {last}'
    return ''


class PlantNode(PlantDiagnostics, PlantRealtime, C.BenchNode):
    """The bench model as a ROS 2 node (see the module docstring)."""

    def __init__(self, scenario_arg: str = '') -> None:
        super().__init__('plant')
        scenario = C.load_scenario_param(self, scenario_arg)
        bench_file = C.declare(self, 'bench', '', 'bench YAML, used when no scenario is given')
        if scenario is None and not bench_file:
            raise C.NodeConfigError('give the scenario (or bench) parameter: a YAML file')
        self.mode = C.clock_mode(self)
        rate = C.declare(self, 'rate', scenario.rate if scenario else 1000.0, 'tick rate, Hz')
        duration = C.declare(self, 'duration', scenario.duration if scenario else 0.0,
                             'run length, s (0: until stopped)')
        self.watchdog_ns = round(C.NS * C.declare(
            self, 'watchdog_timeout', 0.1, 'no command for this long: valve to 0 V, s'))
        self.lockstep_timeout_ns = round(C.NS * C.declare(
            self, 'lockstep_timeout', 1.0, 'lockstep: wall time to wait for a command, s'))
        self.expect_subscribers = C.declare(
            self, 'expect_subscribers', 1, 'joint-state subscriptions to wait for before tick 0')
        self.expect_sensor_subscribers = C.declare(
            self, 'expect_sensor_subscribers', 0,
            'subscriptions each other sensor topic waits for before tick 0')
        self.expect_bulk_subscribers = C.declare(
            self, 'expect_bulk_subscribers', 0,
            'subscriptions of the bulk feed (the recorder) to wait for before tick 0')
        self.expect_recorder = C.declare(
            self, 'expect_recorder', 0, 'recorders whose bag must be open before tick 0 (each '
            f'publishes {C.RECORDER_PROGRESS} from then on)')
        self.expect_command_publishers = C.declare(
            self, 'expect_command_publishers', 1, 'command publishers to wait for before tick 0')
        self.startup_timeout_ns = round(C.NS * C.declare(
            self, 'startup_timeout', 60.0, 'start anyway after this long, s (0: wait forever)'))
        diag_period = C.declare(self, 'diagnostics_period', 1.0, '/diagnostics period, s')
        self.recorder_window = C.declare(
            self, 'recorder_window', 0, 'lockstep: ticks the recorder may lag before the '
            'plant waits for it (0: never wait)')
        self.setpoint_from_signal = C.declare(
            self, 'publish_setpoint', bool(scenario is not None and scenario.closed_loop),
            "lockstep: publish each tick's setpoint (sent ahead by the signal node) before "
            'its state')
        self.expect_setpoint_subscribers = C.declare(
            self, 'expect_setpoint_subscribers', 0,
            'lockstep: setpoint subscriptions to wait for before tick 0')
        self.linger_ns = round(C.NS * C.declare(
            self, 'linger', 0.0, 'after the last tick, stay up to this long until nothing '
            'subscribes the sensor topics any more (the recorder is done), s'))
        for name, value in (('rate', rate), ('watchdog_timeout', self.watchdog_ns),
                            ('lockstep_timeout', self.lockstep_timeout_ns),
                            ('diagnostics_period', diag_period)):
            if not value > 0:
                raise C.NodeConfigError(f'parameter {name}: must be > 0')
        if duration < 0:
            raise C.NodeConfigError('parameter duration: must be >= 0')

        bench = C.bench_config(scenario, bench_file)
        actuator = bench['actuator']
        self.faults = C.make_faults(
            C.declare(self, 'faults', '', 'faults to inject: a JSON list of SI fault mappings '
                      '(hydrobench.simulation.faults.Fault fields), e.g. [{"kind": "sensor_noise", '
                      '"signal": "position", "std": 1e-4}]'),
            C.declare(self, 'fault_seed', 0, 'seed of the faults\' random numbers'))
        if self.faults is not None and self.mode == C.LOCKSTEP and any(
                f.kind == 'dropout' for f in self.faults.faults):
            raise C.NodeConfigError('parameter faults: dropped sensor messages need the '
                                    'real-time clock mode (lockstep pairs every tick)')
        priority = C.declare(self, 'realtime_priority', C.DEFAULT_REALTIME_PRIORITY,
                             'real time: SCHED_FIFO priority of every plant thread (1-99; '
                             '0: normal scheduling); needs root, CAP_SYS_NICE or an rtprio '
                             'limit, else the plant warns and runs with normal scheduling')
        realtime = C.RealtimeScheduling(priority) if priority else None
        self.realtime = realtime if self.mode != C.LOCKSTEP else None
        self.period_ns = C.period_ns(rate)
        self.final_tick = round(duration * rate) if duration > 0 else -1
        self.lockstep = self.mode == C.LOCKSTEP

        qos = C.bench_qos(1000)  # a reader may fall 1 s behind without losing a sample
        self.sensors = M.SampleMessages(self, actuator, qos)
        self.view = declare_live_view(self, actuator, self.lockstep)
        self.clock_pub = M.ClockPublisher(self, qos)
        self.diag_pub = self.create_publisher(DiagnosticArray, T.DIAGNOSTICS.name, 10)
        if self.lockstep:  # commands drive the ticks: taken by the executor
            self.command_sub = self.create_subscription(
                Float64, T.VALVE_COMMAND.name, self._on_command, C.bench_qos(C.LOCKSTEP_DEPTH),
                raw=True)
        else:  # taken by the tick thread at each tick (plant_realtime)
            self.command_sub = self._command_reader(C.bench_qos(1000))
        self.recorder_progress = 0
        self.blocked = False
        self.blocked_since_ns = 0
        self.setpoint_pub = None
        self.setpoints: collections.deque[float] = collections.deque()
        self.setpoint_base = 0  # the tick of setpoints[0]
        self.awaiting_setpoint = False
        self.setpoint_wait_since_ns = 0
        self.setpoints_missing = False
        if self.lockstep:  # the recorder's feed carries what it would read one by one
            self.sensors.bulk.mask |= 1 << B.COMMAND_SLOT
        if self.lockstep and self.setpoint_from_signal:
            self.sensors.bulk.mask |= 1 << B.SETPOINT_SLOT
            self.setpoint_pub = self.create_publisher(Float64, T.SETPOINT.name, qos)
            self.ahead_sub = self.create_subscription(
                Float64MultiArray, C.SIGNAL_AHEAD, self._on_ahead, C.bench_qos(1000))
        self.recorder_lost = False
        if (self.lockstep and self.recorder_window > 0) or self.linger_ns > 0 \
                or self.expect_recorder > 0:
            # its liveliness tells a recorder killed mid-run (or hung) within a lease
            from rclpy.event_handler import SubscriptionEventCallbacks

            self.progress_sub = self.create_subscription(
                UInt64, C.RECORDER_PROGRESS, self._on_progress, C.progress_qos(),
                event_callbacks=SubscriptionEventCallbacks(
                    liveliness=self._on_recorder_liveliness))

        # The model last: DDS discovers and matches the entities above meanwhile.
        self.plant = C.make_plant(scenario, bench)

        # Command state (all times monotonic ns).
        self.good_command = self.plant.command
        self.rt_command = self.plant.command
        self.arrivals: collections.deque[tuple[int, float, bool]] = collections.deque(
            maxlen=4096)
        """Real time: (DDS receive time, ROS ns; value; finite) of commands no tick took yet."""
        self.last_arrival_ns: int | None = None
        """Real time: when the last finite command a tick applied arrived (ROS ns); the
        watchdog counts silence from it to each tick's scheduled time (from tick 0 before
        any came)."""
        self.last_command_tick = 0
        self.received = 0
        self.rejected = C.Burst()
        self.clamped = C.Burst()
        self.ahead_rejected = C.Burst()
        self.missing = 0
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.watchdog_silence_ns = 0
        self.pending: collections.deque[float] = collections.deque()
        self.first = P.FirstCommand(self.lockstep and self.setpoint_pub is not None)

        # Tick state.
        self.k = 0
        self.t0_ns: int | None = None
        self.started = False
        self.finished = False
        self.waiting = False
        self.free_running = False
        self.wait_since_ns = 0
        self.published_ns = 0
        """When the last state went out, system clock ns (DDS's receive times are on it)."""
        self.awaiting_reply = False
        self.solver_error = ''
        self.ticks_late = 0
        self.ticks_skipped = 0
        self.ticks_caught_up = 0
        self.lateness = C.LatencyStats()
        self.round_trip = C.LatencyStats()
        self.diagnostics_due = False
        self.window_ticks = 0
        self.window_late = 0
        self.window_rejected = 0
        self.cpu_mark = (time.monotonic(), time.process_time())

        steady = C.steady_clock()
        self.start_ns = time.monotonic_ns()
        self.ready_since_ns: int | None = None
        self.ready_timer = self.create_timer(C.READY_POLL_S, self._check_ready,
                                             clock=steady)
        self.diag_timer = self.create_timer(diag_period, self._diagnostics_timer,
                                            clock=steady)
        self.tick_thread: threading.Thread | None = None
        self.executor_thread = threading.get_ident()
        self.end_request: Exception | str | None = None
        self.check_timer = None
        self.get_logger().info(
            f'{self.plant.actuator} plant, {self.mode}, {rate:g} Hz, '
            + (f'{duration:g} s' if self.final_tick >= 0 else 'until stopped')
            + f'; waiting for {self.expect_subscribers} joint-state subscriber(s) and '
            f'{self.expect_command_publishers} command publisher(s)'
            + (f' and {self.expect_recorder} recorder(s) with an open bag'
               if self.expect_recorder else ''))

    # ---- start-up -------------------------------------------------------------------

    def _missing_connections(self) -> list[str]:
        """What the graph still lacks before tick 0: each as 'topic: have/need'."""
        wants = [(self.sensors.joint, self.sensors.joint.get_subscription_count(),
                  self.expect_subscribers, 'subscriber'),
                 (self.sensors.bulk_pub, self.sensors.bulk_pub.get_subscription_count(),
                  self.expect_bulk_subscribers, 'subscriber'),
                 (self.command_sub, self.command_sub.get_publisher_count(),
                  self.expect_command_publishers, 'publisher')]
        if self.expect_recorder > 0:  # its progress publisher exists once its bag is open
            wants.append((self.progress_sub, self.progress_sub.get_publisher_count(),
                          self.expect_recorder, 'publisher'))
        wants += [(pub, pub.get_subscription_count(), self.expect_sensor_subscribers,
                   'subscriber') for pub in self.sensors.sensor_publishers]
        if self.setpoint_pub is not None:
            wants += [(self.setpoint_pub, self.setpoint_pub.get_subscription_count(),
                       self.expect_setpoint_subscribers, 'subscriber'),
                      (self.ahead_sub, self.ahead_sub.get_publisher_count(), 1, 'publisher')]
        missing = [f'{entity.topic_name}: {have}/{need} {kind}s'
                   for entity, have, need, kind in wants if have < need]
        if self.view is not None and not self.view.ready():
            missing.append('the Foxglove view')
        return missing

    def _check_ready(self) -> None:
        """Start tick 0 once the graph is connected, and still is READY_SETTLE_NS later."""
        now = time.monotonic_ns()
        missing = self._missing_connections()
        if not missing:
            self.ready_since_ns = self.ready_since_ns or now
            if now - self.ready_since_ns < READY_SETTLE_NS:
                return
        else:
            self.ready_since_ns = None
            if not (self.startup_timeout_ns and now - self.start_ns > self.startup_timeout_ns):
                return
            self.get_logger().warning('graph not connected within startup_timeout '
                                      f'({"; ".join(missing)}): starting anyway')
        self.ready_timer.cancel()
        self._start()

    def _start(self) -> None:
        self.started = True
        self.sensors.refresh()
        self.cpu_mark = (time.monotonic(), time.process_time())
        self.get_logger().info('graph connected: tick 0')
        if self.lockstep:
            self.check_timer = self.create_timer(0.005, self._lockstep_check,
                                                 clock=C.steady_clock())
            self._emit()
            self._pump()  # an open-loop signal's commands may be in already
        else:
            self.check_timer = self.create_timer(0.02, self._realtime_check,
                                                 clock=C.steady_clock())
            self.tick_thread = threading.Thread(target=self._tick_loop, name='plant-tick',
                                                daemon=True)
            self.tick_thread.start()

    # ---- commands -------------------------------------------------------------------

    def _on_command(self, raw: bytes, arrived_ns: int | None = None) -> None:
        """Filter one command (reject non-finite, clamp to +-10 V); lockstep: drive a tick.
        Real time: ``arrived_ns`` is when DDS received it (ROS time; default: now)."""
        now, wall = time.monotonic_ns(), time.time_ns()
        arrived = arrived_ns or wall
        value = C.cdr_float64(raw)
        self.received += 1
        if self.view is not None:  # lockstep: the k-th command taken belongs to tick k
            self.view.command(raw, (self.received - 1 - self.first.surplus) * self.period_ns
                              if self.lockstep else wall)
        if self.awaiting_reply:
            self.round_trip.add(arrived - self.published_ns)
            self.awaiting_reply = False
        received, (value, verdict) = value, filter_command(value, self.good_command)
        finite = verdict != 'rejected'
        if not finite:
            if self.rejected.hit(now):
                self.get_logger().warning(f'rejecting non-finite valve command {received}: '
                                          f'holding {value:g} V')
        else:
            if verdict == 'clamped' and self.clamped.hit(now):
                self.get_logger().warning(f'clamping valve command {received:g} V to +-10 V')
            self.good_command = value
        if not self.lockstep:  # the tick due after its arrival applies it (_command_at)
            self.arrivals.append((arrived, value, finite))
        elif finite:  # a rejected command is no sign of a live controller: no watchdog reset
            self.last_command_tick = self.k
            if self.watchdog_tripped:
                self.watchdog_tripped = False
                self.get_logger().info('valve commands are back')
        if self.lockstep and not self.finished:
            if self.first.holding:  # tick 0's state went out again (plant_prompt.py)
                self.first.hold(raw, value, now)
            else:
                self._take(raw, value)

    def _take(self, raw: bytes, value: float) -> None:
        """Lockstep: the next tick's command (the k-th taken is the one of tick k)."""
        self.first.end()
        # to the recorder as taken (a bulk feed nobody reads is dropped when sent)
        self.sensors.bulk.add(B.COMMAND_SLOT, raw)
        # an open-loop signal sends its commands ahead, also before tick 0
        if self.free_running:
            self.free_running = False
            self.get_logger().info('lockstep: waiting for commands again')
            self.waiting = True
        self.pending.append(value)
        self._pump()

    def _first_command(self, now: int) -> bool:
        """Lockstep tick 0 without a command: send its state again, or take the last of
        the answers once they are quiet (plant_prompt.py); True while answers are held."""
        first = self.first
        taken = first.settled(now)
        if taken is not None:
            self.get_logger().info(
                f'lockstep: tick 0 sent again {first.repeats} time(s); took the last of '
                f'{first.dropped + 1} command(s) that answered it')
            self._take(*taken)
            return True
        if first.repeat_due(now, self.received, self.wait_since_ns):
            self.sensors.joint.publish(self.sensors.last_joint)
            if first.repeats == 1:
                self.get_logger().warning(
                    f'lockstep: tick 0 not answered within {P.PROMPT_NS / 1e9:g} s: '
                    'sending its state again until a command comes')
        return bool(first.answers)

    def _pump(self) -> None:
        """Lockstep: each queued command drives one tick while the plant waits for one."""
        while self.waiting and self.pending and not self.finished:
            self.last_command_tick = self.k
            self._lockstep_advance(self.pending.popleft())

    def _on_ahead(self, msg: Float64MultiArray) -> None:
        """Lockstep: setpoints of the coming ticks from the signal (data[0]: the first tick)."""
        data = msg.data
        if len(data) < 2 or self.finished:
            return
        expected = self.setpoint_base + len(self.setpoints)
        problem = ahead_problem(data[0], expected, self.final_tick)
        if problem:  # never from the signal node: another publisher, or a corrupt message
            if self.ahead_rejected.hit(time.monotonic_ns()):
                self.get_logger().warning(f'{C.SIGNAL_AHEAD}: ignoring setpoints: {problem}')
            return
        first, values = int(data[0]), data[1:]
        if first > expected:  # a gap (never in a sound graph): hold the last value over it
            self.get_logger().warning(f'setpoints from tick {first}, expected {expected}')
            self.setpoints.extend([self.setpoints[-1] if self.setpoints else math.nan]
                                  * (first - expected))
        self.setpoints.extend(values[max(0, expected - first):])
        if self.awaiting_setpoint:
            self._emit()
            self._pump()

    def _on_recorder_liveliness(self, info: object) -> None:
        """The recorder's process stopped asserting liveliness (killed, or hung): stop
        waiting for it, in flow control and when lingering; if it comes back, wait again."""
        lost = getattr(info, 'alive_count', 1) == 0 and getattr(info, 'not_alive_count', 0) > 0
        if lost and not self.recorder_lost:
            self.get_logger().warning(f'the recorder gave no sign of life for '
                                      f'{C.RECORDER_LEASE_S:g} s: not waiting for it')
        self.recorder_lost = lost
        if lost and self.blocked:
            self._lockstep_check()

    def _on_progress(self, msg: UInt64) -> None:
        """Lockstep: the recorder has taken this many ticks; go on if it was behind."""
        self.recorder_progress = msg.data
        if self.blocked:
            self._emit()
            self._pump()

    def _held_command(self, tick_ns: int, command: float | None = None) -> float:
        """The command for this tick (``command``, or the last good one), or 0 V after the
        watchdog timeout.

        Silence is counted in sim time in lockstep (ticks since the last finite command);
        in real time from the last finite command's DDS arrival to ``tick_ns``, the tick's
        scheduled ROS time, so the watchdog trips at the first tick due more than
        ``watchdog_timeout`` after that arrival, however late the tick thread runs.
        """
        if self.lockstep:
            silent = (self.k - self.last_command_tick) * self.period_ns
        else:
            since = self.last_arrival_ns if self.last_arrival_ns is not None else self.t0_ns
            silent = 0 if since is None else tick_ns - since
        if silent > self.watchdog_ns:
            if not self.watchdog_tripped:
                self.watchdog_tripped = True
                self.watchdog_trips += 1
                self.watchdog_silence_ns = silent
                # 0 V is now the held value: a rejected command after the trip, or a late
                # tick before the next command's arrival, applies 0 V, not the stale one
                self.good_command = 0.0
                self.rt_command = 0.0
                self.get_logger().warning(
                    f'no valve command for {silent / 1e9:.3f} s: valve to 0 V')
            return 0.0
        return self.good_command if command is None else command

    # ---- ticks ----------------------------------------------------------------------

    def _publish_tick(self, k: int) -> None:
        """Publish the state at tick ``k`` (lockstep: /clock and the setpoint first)."""
        sample = self.plant.sample()
        if self.faults is not None:
            self.faults.act_on_plant(self.plant.time, self.plant)
            sample = self.faults.sample(self.plant.time, sample)
        # the work done, the tick's messages go out back to back: a controller then wakes
        # once for its setpoint and state (the state triggers it)
        if self.lockstep:
            t_ns = k * self.period_ns
            self.clock_pub.publish(t_ns)
            if self.setpoint_pub is not None:
                setpoint = M.FLOAT64_CDR.pack(M.CDR_LE, self._setpoint(k))
                self.setpoint_pub.publish(setpoint)
                if self.sensors.bulk_active:
                    self.sensors.bulk.add(B.SETPOINT_SLOT, setpoint)
        else:
            t_ns = self.t0_ns + k * self.period_ns
        if sample is None:  # a dropped measurement (faults)
            return
        self.sensors.publish(sample, t_ns)
        self.published_ns = time.time_ns()
        self.awaiting_reply = True
        self.window_ticks += 1
        if self.view is not None:
            self.view.tick(sample, t_ns)

    def _advance_to(self, k: int, command: float) -> bool:
        """Advance the model to tick ``k`` holding ``command``; False if the solver failed."""
        if self.faults is not None:
            command = self.faults.command(self.plant.time, command)
        try:
            self.plant.advance(k * self.period_ns / C.NS, command)
        except Exception as exc:  # SolverError, or a numba error on a broken state
            self._solver_failed(exc)
            return False
        return True

    def _wait_for_command(self) -> None:
        self.waiting = True
        self.wait_since_ns = time.monotonic_ns()

    def _lockstep_advance(self, command: float) -> None:
        """Tick k got its command: advance to k+1 and publish it (or end after the last)."""
        k = self.k
        self.waiting = False
        if k == self.final_tick:
            self._complete()
            return
        if not self._advance_to(k + 1, command):
            return
        self.k = k + 1
        self._emit()

    def _emit(self) -> None:
        """Publish tick k and wait for its command, unless the recorder lags too far or
        (closed loop) the tick's setpoint has not come yet."""
        if self.recorder_window and self.k - self.recorder_progress > self.recorder_window:
            if not self.blocked:
                self.blocked = True
                self.blocked_since_ns = time.monotonic_ns()
                self.sensors.send_bulk()  # the recorder's progress may wait on these ticks
            return
        self.blocked = False
        if self.setpoint_pub is not None and not (
                self.setpoints_missing or self.k < self.setpoint_base + len(self.setpoints)):
            if not self.awaiting_setpoint:
                self.awaiting_setpoint = True
                self.setpoint_wait_since_ns = time.monotonic_ns()
            return
        self.awaiting_setpoint = False
        self._publish_tick(self.k)
        self._wait_for_command()

    def _setpoint(self, k: int) -> float:
        """The setpoint of tick ``k`` (the last one known when the signal stopped sending)."""
        setpoints = self.setpoints
        while self.setpoint_base < k and len(setpoints) > 1:
            setpoints.popleft()
            self.setpoint_base += 1
        return setpoints[0] if setpoints else math.nan

    def _lockstep_check(self) -> None:
        """Bounded waits: for a command (then run freely) and for a lagging recorder."""
        if self.finished:
            return
        now = time.monotonic_ns()
        if self.waiting and not self.first.done and self._first_command(now):
            return
        if self.awaiting_setpoint or self.blocked or (
                self.waiting and now - self.wait_since_ns > 2_000_000):
            self.sensors.send_bulk()  # what the plant waits for may wait on these ticks
        if self.awaiting_setpoint and now - self.setpoint_wait_since_ns > self.lockstep_timeout_ns:
            self.get_logger().warning(f'lockstep: no setpoint for tick {self.k} within '
                                      f'{self.lockstep_timeout_ns / 1e9:g} s: holding the last')
            self.setpoints_missing = True
            self._emit()
            self._pump()
            return
        if self.blocked:
            gone = self.progress_sub.get_publisher_count() == 0 or self.recorder_lost
            if gone or now - self.blocked_since_ns > RECORDER_TIMEOUT_NS:
                self.get_logger().warning(
                    'the recorder ' + ('is gone' if gone else 'stopped reporting progress')
                    + ': not waiting for it any more')
                self.recorder_window = 0
                self._emit()
                self._pump()
            return
        if self.waiting and now - self.wait_since_ns > self.lockstep_timeout_ns:
            self.get_logger().warning(f'lockstep: no command for tick {self.k} within '
                                      f'{self.lockstep_timeout_ns / 1e9:g} s: holding the '
                                      'last one and running on until commands return')
            self.free_running = True
            self.waiting = False
            self.first.end()
            # the recorder completes a tick with its command: without commands it cannot
            # report progress, so flow control would only stall the plant (RECORDER_TIMEOUT)
            self.recorder_window = 0
        if not self.free_running:
            return
        deadline = now + 4_000_000
        while (self.free_running and not self.finished and not self.blocked
               and not self.awaiting_setpoint and time.monotonic_ns() < deadline):
            self.missing += 1
            self.waiting = True
            self._lockstep_advance(self._held_command(0))
            self.waiting = False

    def _complete(self) -> None:
        """The scenario is over: report, let the recorder finish (``linger``), then end.

        From the tick thread this only asks the executor to do it (timers are made there).
        """
        if self.finished:
            return
        if self._in_tick_thread():
            self.end_request = 'done'
            return
        self.finished = True
        self.waiting = False
        self._join_tick_thread()
        self.sensors.send_bulk()
        if self.check_timer is not None:
            self.check_timer.cancel()
        self._publish_diagnostics()
        self.get_logger().info(f'scenario done at tick {self.k}')
        self.done_at_ns = time.monotonic_ns()
        self.linger_timer = self.create_timer(0.02, self._linger, clock=C.steady_clock())

    def _linger(self) -> None:
        listening = not self.recorder_lost and any(
            p.get_subscription_count()
            for p in [*self.sensors.sensor_publishers, self.sensors.bulk_pub])
        if listening and time.monotonic_ns() - self.done_at_ns < self.linger_ns:
            return
        self.linger_timer.cancel()
        C.flush_publishers(self._tail_publishers())
        self.request_stop(0, 'done')

    def _tail_publishers(self) -> list:
        """The publishers whose last messages a reader still needs at the end of the run.

        The joint state's planned readers (the controller, the real-time signal) are done
        with it once the scenario is over; waiting for their acknowledgement costs up to the
        DDS heartbeat period (about 2 s a run). A reader beyond those (a foreign recorder)
        gets the flush. A recorder found dead (``recorder_lost``) stays matched until DDS
        drops it and never acknowledges: then only the diagnostics are flushed."""
        if self.recorder_lost:
            return [self.diag_pub]
        joint = self.sensors.joint
        extra_reader = joint.get_subscription_count() > self.expect_subscribers
        return [*self.sensors.sensor_publishers, self.sensors.bulk_pub, self.diag_pub,
                *([joint] if extra_reader else [])]

    def _solver_failed(self, exc: Exception) -> None:
        if self._in_tick_thread():
            self.end_request = exc
            return
        self.solver_error = str(exc)
        self.finished = True
        self._join_tick_thread()
        self.sensors.send_bulk()
        if self.check_timer is not None:
            self.check_timer.cancel()
        self.get_logger().error(f'solver failed, plant stopped: {exc}')
        self._publish_diagnostics()
        C.flush_publishers(self._tail_publishers())
        self.request_stop(C.EXIT_SOLVER, 'solver failed')

    def finish(self, executor: object) -> None:
        """On SIGINT/SIGTERM: deliver what was published before the process ends."""
        del executor
        if not self.finished:
            self.finished = True
            self._join_tick_thread()
            self.sensors.send_bulk()
            # as long as the recorder may take to drain (its drain_timeout): a recorder
            # that lags still receives every tick published before the stop
            C.flush_publishers(self.sensors.publishers, 3.0)

    def _join_tick_thread(self) -> None:
        """Wait (bounded) for the tick thread to see ``finished`` and leave its loop."""
        if self.tick_thread is not None and not self._in_tick_thread():
            self.tick_thread.join(timeout=1.0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``plant`` executable."""
    return C.run('plant', lambda own: PlantNode(own.scenario), argv)


if __name__ == '__main__':
    sys.exit(main())
