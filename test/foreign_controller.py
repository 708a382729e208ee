"""A controller written only against the bench's topic contract (docs/interface.md).

It imports rclpy and the message packages, nothing of hydrobench: a P controller on the
cylinder rod position, u = kp (setpoint - position), clamped to +-10 V, one command per
joint state received. Usage: ``python foreign_controller.py [kp V/m]``; stops on SIGINT or
SIGTERM.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


class ForeignController(Node):
    """P position control of the bench cylinder through its topics."""

    def __init__(self, kp: float) -> None:
        super().__init__('foreign_controller')
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.kp = kp
        self.setpoint: float | None = None
        self.command = Float64()
        self.pub = self.create_publisher(Float64, '/bench/valve/command', qos)
        self.create_subscription(Float64, '/bench/setpoint', self.on_setpoint, qos)
        self.create_subscription(JointState, '/bench/cylinder/joint_state', self.on_state, qos)

    def on_setpoint(self, msg: Float64) -> None:
        self.setpoint = msg.data

    def on_state(self, msg: JointState) -> None:
        if self.setpoint is None or not msg.position:
            return
        u = self.kp * (self.setpoint - msg.position[0])
        self.command.data = max(-10.0, min(10.0, u))
        self.pub.publish(self.command)


def main() -> int:
    kp = float(sys.argv[1]) if len(sys.argv) > 1 else 200.0
    rclpy.init()
    node = ForeignController(kp)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
