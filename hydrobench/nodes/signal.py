"""The signal node: the scenario's stimulus as valve command (open loop) or setpoint.

* Lockstep: the values of the plant's ticks (stimulus at t_k = k / rate) go out ahead of the
  plant, up to AHEAD_TICKS beyond the last /clock seen, so the plant never waits for them.
  Open loop they are the valve commands (the plant takes the k-th for tick k); closed loop
  they go to the plant on SIGNAL_AHEAD, tagged with their tick, and the plant publishes each
  on /bench/setpoint just before its tick's state (a controller keeping the latest setpoint
  thus has tick k's when it answers tick k's state).
* Real time: a publishing thread sleeps to each tick's deadline on the monotonic clock (as
  the plant's tick thread does) and publishes the value at the time since the plant's tick
  0 (the stamp of the first joint state received). A deadline it wakes late for is still
  published, late: no tick goes missing.

Before it starts it waits until its own publisher has ``expect_subscribers`` matched
subscriptions, so no message is lost to a subscriber that is not there yet.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Sequence

from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, UInt8MultiArray

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import bulk as B
from hydrobench.nodes import common as C
from hydrobench.nodes import stimulus_param

OUTPUTS = ('auto', 'command', 'setpoint')


class SignalNode(C.BenchNode):
    """Publishes the scenario's stimulus (see the module docstring)."""

    def __init__(self, scenario_arg: str = '') -> None:
        super().__init__('signal')
        stimulus = C.declare(self, 'stimulus', '', 'the stimulus as JSON, SI (the launcher '
                             'gives it, sparing the scenario load): {"kind": "Steps", ...}')
        scenario = None if stimulus else C.load_scenario_param(self, scenario_arg)
        if scenario is None and not stimulus:
            raise C.NodeConfigError('give the scenario parameter: a scenario YAML file')
        try:
            self.stimulus = scenario.stimulus if scenario else stimulus_param.from_json(stimulus)
        except ValueError as exc:
            raise C.NodeConfigError(f'parameter stimulus: {exc}') from None
        self.mode = C.clock_mode(self)
        rate = C.declare(self, 'rate', scenario.rate if scenario else 1000.0,
                         'tick rate of the plant, Hz')
        duration = C.declare(self, 'duration', scenario.duration if scenario else 0.0,
                             'run length, s (0: until stopped)')
        actuator = C.declare(self, 'actuator', scenario.actuator if scenario else 'cylinder',
                             "'cylinder' or 'motor': whose joint state starts real time")
        output = C.declare(self, 'output', 'auto',
                           "'command', 'setpoint' or 'auto' (setpoint if the loop is closed)")
        self.expect_subscribers = C.declare(
            self, 'expect_subscribers', 1, 'matched subscriptions to wait for before starting')
        if output not in OUTPUTS:
            raise C.NodeConfigError(f'parameter output: must be one of {OUTPUTS}, got {output!r}')
        if not rate > 0:
            raise C.NodeConfigError('parameter rate: must be > 0')
        if actuator not in S.JOINT_NAMES:
            raise C.NodeConfigError("parameter actuator: must be 'cylinder' or 'motor'")
        if output == 'auto':
            output = 'setpoint' if scenario is not None and scenario.closed_loop else 'command'
        self.lockstep = self.mode == C.LOCKSTEP
        self.period_ns = C.period_ns(rate)
        self.final_tick = round(duration * rate) if duration > 0 else -1
        self.batched = self.lockstep and output == 'setpoint'
        if self.batched:
            topic, msgtype = C.SIGNAL_AHEAD, Float64MultiArray
        else:
            topic = T.SETPOINT.name if output == 'setpoint' else T.VALVE_COMMAND.name
            msgtype = Float64
        # as the plant's: a reader may fall 1 s behind (1000 ticks) without losing a value
        self.pub = self.create_publisher(msgtype, topic, C.bench_qos(1000))
        self.msg = Float64()
        self.trigger_topic = S.joint_topic(actuator)
        self.sub = None
        self.ready = False
        follow_bulk = C.declare(self, 'follow_bulk', False, "lockstep: follow the plant's "
                                'ticks on its bulk feed (every 20 ticks), not on /clock')
        self.follows_bulk = self.lockstep and follow_bulk
        if self.follows_bulk:  # at once: the plant may tick when output is matched
            self.clock_sub = self.create_subscription(
                UInt8MultiArray, B.BULK_TOPIC, self._on_bulk, C.bench_qos(1000), raw=True)
        elif self.lockstep:
            self.clock_sub = self.create_subscription(
                ClockMsg, T.CLOCK_TOPIC.name, self._on_clock, C.bench_qos(1000), raw=True)
        self.sent = 0
        """Lockstep: ticks whose value has gone out."""
        self.thread: threading.Thread | None = None
        self.stopping = False
        self.t0_ns: int | None = None
        self.published = 0
        self.ready_timer = self.create_timer(C.READY_POLL_S, self._check_ready,
                                             clock=C.steady_clock())
        self.get_logger().info(f'{self.mode} {output} on {topic}; waiting for '
                               f'{self.expect_subscribers} subscriber(s)')

    def _check_ready(self) -> None:
        if self.pub.get_subscription_count() < self.expect_subscribers:
            return
        self.ready_timer.cancel()
        self.ready = True
        if self.lockstep:
            self._send_ahead(0)
            self.get_logger().info('connected; following the plant\'s ticks on '
                                   + (B.BULK_TOPIC if self.follows_bulk else '/clock'))
        else:
            self.sub = self.create_subscription(
                JointState, self.trigger_topic, self._on_state, C.bench_qos(), raw=True)
            self.get_logger().info(f'connected; waiting for tick 0 on {self.trigger_topic}')

    # ---- lockstep ---------------------------------------------------------------------

    def _on_clock(self, raw: bytes) -> None:
        if self.ready:
            self._send_ahead(C.cdr_stamp_ns(raw) // self.period_ns)

    def _on_bulk(self, raw: bytes) -> None:
        if self.ready:
            stamps = [C.cdr_stamp_ns(cdr) for group in B.unpack(raw) for slot, cdr in group
                      if slot == B.JOINT_SLOT]
            if stamps:
                self._send_ahead(max(stamps) // self.period_ns)
        if self.sent > self.final_tick >= 0 and self.follows_bulk:
            # all sent and the plant ticking (before tick 0 it waits for this subscription):
            # leave the feed, whose last reader the plant lingers for (the recorder)
            self.destroy_subscription(self.clock_sub)
            self.follows_bulk = False

    def _send_ahead(self, tick: int) -> None:
        """Send the values up to ``tick + AHEAD_TICKS`` (and not beyond the last tick), in
        batches of at least half of that."""
        until = tick + C.AHEAD_TICKS
        if self.final_tick >= 0:
            until = min(until, self.final_tick)
        due = until + 1 - self.sent
        if due <= 0 or (self.sent and due < C.AHEAD_TICKS // 2 and until != self.final_tick):
            return
        ticks = range(self.sent, until + 1)
        values = [self.stimulus.value(k * self.period_ns / C.NS) for k in ticks]
        if self.batched:
            self.pub.publish(Float64MultiArray(data=[float(self.sent), *values]))
        else:
            for value in values:
                self.msg.data = value
                self.pub.publish(self.msg)
        self.sent = until + 1
        self.published += len(values)

    # ---- real time --------------------------------------------------------------------

    def _on_state(self, raw: bytes) -> None:
        if self.t0_ns is None:
            self.t0_ns = C.cdr_stamp_ns(raw)
            self.thread = threading.Thread(target=self._publish_loop, name='signal-tick',
                                           daemon=True)
            self.thread.start()

    def _publish_loop(self) -> None:
        """Real time: sleep to each tick's deadline and publish that tick's value; a late
        wake-up publishes every deadline it passed (none is left out)."""
        period = self.period_ns
        ros_minus_monotonic = self.get_clock().now().nanoseconds - time.monotonic_ns()
        t0_monotonic = self.t0_ns - ros_minus_monotonic
        k = max(0, (time.monotonic_ns() - t0_monotonic) // period)  # the current tick: now
        while not self.stopping:
            deadline = t0_monotonic + k * period
            wait = deadline - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait / C.NS)
            if self.stopping:
                break
            self.msg.data = self.stimulus.value(k * period / C.NS)
            self.pub.publish(self.msg)
            self.published += 1
            k += 1

    def finish(self, executor: object) -> None:
        """Deliver the last messages to the reliable subscribers before exiting."""
        del executor
        self.stopping = True
        if self.thread is not None:
            self.thread.join(timeout=1.0)
        C.flush_publishers([self.pub], 1.0)
        self.get_logger().info(f'published {self.published} values')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``signal`` executable."""
    return C.run('signal', lambda own: SignalNode(own.scenario), argv)


if __name__ == '__main__':
    sys.exit(main())
