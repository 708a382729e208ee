"""Controller gains change while running, without a bump; bad ones are refused."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def test_gain_change_is_bumpless_and_checked(ros_env: dict[str, str]) -> None:
    rclpy = pytest.importorskip('rclpy')
    from rclpy.parameter import Parameter

    from hydrobench.nodes.controller import ControllerNode

    rclpy.init(args=['controller', '--ros-args', '-p', 'kp:=200', '-p', 'ki:=50.0'])
    try:
        node = ControllerNode()
        sent = []
        node.pub.publish = lambda msg: sent.append(msg.data)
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
