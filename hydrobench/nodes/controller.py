"""The controller node: hydrobench's PID on the plant's joint state, out on the valve command.

The controlled variable is the joint's position (cylinder rod, m; motor angle, rad) or its
velocity (motor speed, rad/s). Gains, output limits, anti-windup and derivative filter are
ROS parameters (SI units, defaults from the scenario's ``controller`` section) and may be
changed while running; a change goes through ``PID.set_gains`` and does not bump the output.

Each measurement gives one command, using the latest setpoint, in both clock modes: in
lockstep the graph delivers tick k's setpoint before tick k's state (docs/interface.md).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from typing import Any

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hydrobench.control.pid import PID, PIDGains
from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import common as C
from hydrobench.nodes import sensors as M

GAIN_FIELDS = tuple(f.name for f in dataclasses.fields(PIDGains))
FIXED = ('scenario', 'clock_mode', 'rate', 'measurement', 'actuator', 'expect_subscribers')
"""Parameters read once at start; changing them later is refused."""

_UNITS = {
    'kp': 'V per unit of error (m, rad or rad/s)',
    'ki': 'V per unit of error and second',
    'kd': 'V s per unit of error',
    'derivative_filter': 'Tf of the derivative filter, s (0: none)',
    'setpoint_weight': 'b: proportional on b r - y',
    'derivative_setpoint_weight': 'c: derivative on c r - y',
    'feedforward': 'V per unit of setpoint rate',
    'output_min': 'lowest command, V',
    'output_max': 'highest command, V',
    'anti_windup': "'none', 'clamping' or 'back_calculation'",
    'tracking_time': 'Tt of back-calculation, s (0: automatic)',
}


class ControllerNode(C.BenchNode):
    """P/PI/PID position or velocity controller (see the module docstring)."""

    def __init__(self, scenario_arg: str = '') -> None:
        super().__init__('controller')
        scenario = C.load_scenario_param(self, scenario_arg)
        self.mode = C.clock_mode(self)
        rate = C.declare(self, 'rate', scenario.rate if scenario else 1000.0,
                         'control rate, Hz (the PID period is 1/rate)')
        circuit = scenario.circuit if scenario else ''
        measurement = C.declare(
            self, 'measurement', 'velocity' if circuit == 'motor_velocity_servo' else 'position',
            "controlled variable: 'position' or 'velocity'")
        actuator = C.declare(self, 'actuator', scenario.actuator if scenario else 'cylinder',
                             "'cylinder' or 'motor'")
        self.expect_subscribers = C.declare(
            self, 'expect_subscribers', 1, 'matched command subscriptions to wait for')
        if measurement not in ('position', 'velocity'):
            raise C.NodeConfigError("parameter measurement: must be 'position' or 'velocity'")
        if actuator not in S.JOINT_NAMES:
            raise C.NodeConfigError("parameter actuator: must be 'cylinder' or 'motor'")
        if not rate > 0:
            raise C.NodeConfigError('parameter rate: must be > 0')
        base = (scenario.controller if scenario and scenario.controller else None) or PIDGains()
        values = {name: C.declare(self, name, getattr(base, name), _UNITS[name])
                  for name in GAIN_FIELDS}
        gains = PIDGains(**values)
        self.pid = PID(gains, C.period_ns(rate) / C.NS)
        self.use_velocity = measurement == 'velocity'
        self.lockstep = self.mode == C.LOCKSTEP
        self.setpoint: float | None = None
        self.measured: float | None = None
        self.updates = 0

        depth = C.LOCKSTEP_DEPTH if self.lockstep else None
        self.pub = self.create_publisher(Float64, T.VALVE_COMMAND.name,
                                         C.bench_qos(1000 if depth else None))
        self.sub_qos = C.bench_qos(depth)
        self.setpoint_sub = self.create_subscription(
            Float64, T.SETPOINT.name, self._on_setpoint, self.sub_qos, raw=True)
        self.state_topic = S.joint_topic(actuator)
        self.state_sub = None
        self.add_on_set_parameters_callback(self._on_parameters)
        self.ready_timer = self.create_timer(C.READY_POLL_S, self._check_ready,
                                             clock=C.steady_clock())
        self.get_logger().info(f'{self.mode} PID on {actuator} {measurement}: {gains}')

    def _check_ready(self) -> None:
        if self.pub.get_subscription_count() < self.expect_subscribers:
            return
        self.ready_timer.cancel()
        self.state_sub = self.create_subscription(
            JointState, self.state_topic, self._on_state, self.sub_qos, raw=True)
        self.get_logger().info(f'connected; following {self.state_topic}')

    def _on_setpoint(self, raw: bytes) -> None:
        self.setpoint = C.cdr_float64(raw)

    def _on_state(self, raw: bytes) -> None:
        # read from the CDR (raw subscriptions): no message object per tick
        value = C.cdr_joint_first(raw, 1 if self.use_velocity else 0)
        if value is not None and self.setpoint is not None:
            self._update(self.setpoint, value)

    def _update(self, setpoint: float, measured: float) -> None:
        self.setpoint, self.measured = setpoint, measured
        # published as CDR, as the plant's topics: serialising a Float64 object cost more
        self.pub.publish(M.FLOAT64_CDR.pack(M.CDR_LE, self.pid.update(setpoint, measured)))
        self.updates += 1

    def _on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Take new gains without a bump; refuse invalid ones and start-up parameters."""
        changes: dict[str, Any] = {}
        for param in params:
            if param.name in FIXED:
                return SetParametersResult(successful=False,
                                           reason=f'{param.name} is read at start only')
            if param.name in GAIN_FIELDS:
                try:
                    changes[param.name] = C.checked_value(
                        param.name, param.value, getattr(self.pid.gains, param.name))
                except C.NodeConfigError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        if not changes:
            return SetParametersResult(successful=True)
        try:
            gains = dataclasses.replace(self.pid.gains, **changes)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if self.updates and self.setpoint is not None and self.measured is not None:
            self.pid.set_gains(gains, self.setpoint, self.measured)
        else:
            self.pid.gains = gains
        self.get_logger().info(f'new gains: {changes}')
        return SetParametersResult(successful=True)

    def finish(self, executor: object) -> None:
        """Deliver the last commands to the reliable subscribers before exiting."""
        del executor
        C.flush_publishers([self.pub], 1.0)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``controller`` executable."""
    return C.run('controller', lambda own: ControllerNode(own.scenario), argv)


if __name__ == '__main__':
    sys.exit(main())
