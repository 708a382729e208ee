"""The signal node: the scenario's stimulus as valve command (open loop) or setpoint.

* Lockstep: one message per plant tick, triggered by the plant's joint state for that tick
  and holding the stimulus value at its stamp (sim time), so the k-th message belongs to
  tick k.
* Real time: a wall-clock timer at ``rate`` publishes the value at the time since the
  plant's tick 0 (the stamp of the first joint state received).

Before it listens to the plant it waits until its own publisher has ``expect_subscribers``
matched subscriptions, so no message is lost to a subscriber that is not there yet.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import common as C

OUTPUTS = ('auto', 'command', 'setpoint')


class SignalNode(C.BenchNode):
    """Publishes the scenario's stimulus (see the module docstring)."""

    def __init__(self, scenario_arg: str = '') -> None:
        super().__init__('signal')
        scenario = C.load_scenario_param(self, scenario_arg)
        if scenario is None:
            raise C.NodeConfigError('give the scenario parameter: a scenario YAML file')
        self.stimulus = scenario.stimulus
        self.mode = C.clock_mode(self)
        rate = C.declare(self, 'rate', scenario.rate, 'real time: publishing rate, Hz')
        output = C.declare(self, 'output', 'auto',
                           "'command', 'setpoint' or 'auto' (setpoint if the loop is closed)")
        self.expect_subscribers = C.declare(
            self, 'expect_subscribers', 1, 'matched subscriptions to wait for before starting')
        if output not in OUTPUTS:
            raise C.NodeConfigError(f'parameter output: must be one of {OUTPUTS}, got {output!r}')
        if not rate > 0:
            raise C.NodeConfigError('parameter rate: must be > 0')
        if output == 'auto':
            output = 'setpoint' if scenario.closed_loop else 'command'
        topic = T.SETPOINT.name if output == 'setpoint' else T.VALVE_COMMAND.name
        self.lockstep = self.mode == C.LOCKSTEP
        self.period_s = C.period_ns(rate) / C.NS
        depth = C.LOCKSTEP_DEPTH if self.lockstep else None
        self.pub = self.create_publisher(Float64, topic, C.bench_qos(1000 if depth else None))
        self.msg = Float64()
        self.trigger_topic = S.joint_topic(scenario.actuator)
        self.trigger_qos = C.bench_qos(depth)
        self.sub = None
        self.timer = None
        self.t0_ns: int | None = None
        self.published = 0
        self.ready_timer = self.create_timer(0.02, self._check_ready, clock=C.steady_clock())
        self.get_logger().info(f'{self.mode} {output} on {topic}; waiting for '
                               f'{self.expect_subscribers} subscriber(s)')

    def _check_ready(self) -> None:
        if self.pub.get_subscription_count() < self.expect_subscribers:
            return
        self.ready_timer.cancel()
        self.sub = self.create_subscription(
            JointState, self.trigger_topic, self._on_state, self.trigger_qos, raw=True)
        self.get_logger().info(f'connected; following {self.trigger_topic}')

    def _publish(self, t_ns: int) -> None:
        self.msg.data = self.stimulus.value(t_ns / C.NS)
        self.pub.publish(self.msg)
        self.published += 1

    def _on_state(self, raw: bytes) -> None:
        stamp = C.cdr_stamp_ns(raw)
        if self.lockstep:
            self._publish(stamp)
        elif self.t0_ns is None:
            self.t0_ns = stamp
            self._publish(self.get_clock().now().nanoseconds - stamp)
            self.timer = self.create_timer(self.period_s, self._tick)

    def _tick(self) -> None:
        self._publish(self.get_clock().now().nanoseconds - self.t0_ns)

    def finish(self, executor: object) -> None:
        """Deliver the last messages to the reliable subscribers before exiting."""
        del executor
        if self.timer is not None:
            self.timer.cancel()
        C.flush_publishers([self.pub], 1.0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``signal`` executable."""

    def make(own: argparse.Namespace) -> SignalNode:
        return SignalNode(own.scenario)

    return C.run('signal', make, argv)


if __name__ == '__main__':
    sys.exit(main())
