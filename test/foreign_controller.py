"""A controller written only against the bench's topic contract (docs/interface.md).

It imports rclpy and the message packages, nothing of hydrobench: a P controller on the
cylinder rod position, u = kp (setpoint - position), clamped to +-10 V, one command per
joint state received, using the latest setpoint received. Usage:
``python foreign_controller.py [kp V/m] [--events] [--state-first] [--skip-first]
[--answer-first-late]``: ``--events`` spins rclpy's events executor instead of
``rclpy.spin``, ``--state-first`` subscribes the joint state before the setpoint. The last
two act out what a starved controller process does at tick 0: ``--skip-first`` never
answers the first state (its command lost), ``--answer-first-late`` sends its answer only
when the next state has come, just before that one's. Stops on SIGINT or SIGTERM.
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

    def __init__(self, kp: float, state_first: bool = False, first: str = '') -> None:
        super().__init__('foreign_controller')
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.kp = kp
        self.first = first
        self.late: Float64 | None = None
        self.setpoint: float | None = None
        self.command = Float64()
        self.pub = self.create_publisher(Float64, '/bench/valve/command', qos)
        subscriptions = [(Float64, '/bench/setpoint', self.on_setpoint),
                         (JointState, '/bench/cylinder/joint_state', self.on_state)]
        for msgtype, topic, callback in subscriptions[::-1] if state_first else subscriptions:
            self.create_subscription(msgtype, topic, callback, qos)

    def on_setpoint(self, msg: Float64) -> None:
        self.setpoint = msg.data

    def on_state(self, msg: JointState) -> None:
        if self.setpoint is None or not msg.position:
            return
        u = self.kp * (self.setpoint - msg.position[0])
        self.command.data = max(-10.0, min(10.0, u))
        if self.first:  # the first state answered: never, or at the next one
            if self.first == '--answer-first-late':
                self.late = Float64(data=self.command.data)
            self.first = ''
            return
        if self.late is not None:
            self.pub.publish(self.late)
            self.late = None
        self.pub.publish(self.command)


def main() -> int:
    args = [a for a in sys.argv[1:] if not a.startswith('--')]
    kp = float(args[0]) if args else 200.0
    rclpy.init()
    first = next((a for a in ('--skip-first', '--answer-first-late') if a in sys.argv), '')
    node = ForeignController(kp, '--state-first' in sys.argv, first)
    try:
        if '--events' in sys.argv:
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor()
            executor.add_node(node)
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.5)
        else:
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
