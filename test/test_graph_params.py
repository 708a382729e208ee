"""Controller gains change while running, without a bump; bad ones are refused."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def test_gain_change_is_bumpless_and_checked(ros_env: dict[str, str]) -> None:
    rclpy = pytest.importorskip('rclpy')
    from rclpy.parameter import Parameter

    from hydrobench.nodes.common import cdr_float64
    from hydrobench.nodes.controller import ControllerNode

    rclpy.init(args=['controller', '--ros-args', '-p', 'kp:=200', '-p', 'ki:=50.0'])
    try:
        node = ControllerNode()
        sent = []
        node.pub.publish = lambda raw: sent.append(cdr_float64(raw))  # CDR, as sent
        for _ in range(5):
            node._update(0.2, 0.19)
        result = node.set_parameters([Parameter('kp', value=400.0),
                                      Parameter('derivative_filter', value=0.002)])
        assert all(r.successful for r in result)
        node._update(0.2, 0.19)
        # the integral keeps growing by ki * h * e; the proportional change is absorbed
        step = 50.0 * 1e-3 * 0.01
        assert sent[-1] == pytest.approx(sent[-2] + step, abs=1e-12)
        assert node.pid.gains.kp == 400.0
        refused = node.set_parameters([Parameter('output_min', value=20.0)])
        assert not refused[0].successful and 'output_min' in refused[0].reason
        assert not node.set_parameters([Parameter('rate', value=10.0)])[0].successful
        assert not node.set_parameters([Parameter('kp', value='big')])[0].successful
        assert node.pid.gains.output_min == -10.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_derivative_changes_run_the_control_library_bumplessly(ros_env: dict[str, str]) -> None:
    """kd and the derivative filter changed while the measurement ramps: the node's outputs
    are those of the control library's PID switched with set_gains at the same sample (the
    node runs that implementation), and the output does not jump where a plain switch of
    the gains would jump by volts."""
    rclpy = pytest.importorskip('rclpy')
    from rclpy.parameter import Parameter

    from hydrobench.control.pid import PID, PIDGains
    from hydrobench.nodes.common import cdr_float64
    from hydrobench.nodes.controller import ControllerNode

    old = PIDGains(kp=200.0, ki=50.0, kd=2.0, derivative_filter=0.005)
    new = PIDGains(kp=300.0, ki=50.0, kd=4.0, derivative_filter=0.01)
    rclpy.init(args=['controller', '--ros-args', '-p', 'kp:=200', '-p', 'ki:=50.0',
                     '-p', 'kd:=2.0', '-p', 'derivative_filter:=0.005'])
    try:
        node = ControllerNode()
        sent: list[float] = []
        node.pub.publish = lambda raw: sent.append(cdr_float64(raw))  # CDR, as sent
        reference = PID(old, 1e-3)
        expected = []
        measurements = [0.19 + 2e-5 * i for i in range(40)]  # 20 mm/s towards 0.2 m
        for i, x in enumerate(measurements):
            if i == 30:
                result = node.set_parameters([
                    Parameter('kp', value=new.kp), Parameter('kd', value=new.kd),
                    Parameter('derivative_filter', value=new.derivative_filter)])
                assert all(r.successful for r in result)
                reference.set_gains(new, 0.2, measurements[i - 1])
            node._update(0.2, x)
            expected.append(reference.update(0.2, x))
        assert sent == expected
        assert node.pid.gains.kd == 4.0 and node.pid.gains.derivative_filter == 0.01
        # a plain switch would add (kp' - kp) e = 100 V/m * 9.4 mm = 0.94 V at once; the
        # output moves on by about its step before the switch instead
        plain_jump = (new.kp - old.kp) * (0.2 - measurements[29])
        assert plain_jump > 0.9
        step_before = abs(sent[29] - sent[28])
        assert abs(sent[30] - sent[29]) < 3 * step_before + 1e-3 < 0.1 * plain_jump
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
