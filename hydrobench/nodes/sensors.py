"""The plant's sensor topics packed as CDR: one-joint JointState, Float64, FluidPressure, Clock.

``SampleMessages`` publishes a Sample's measurements on the topics of io.samples (so the
graph and the offline run publish the same topics), as CDR packed with ``struct``: 3-4x
cheaper than filling message objects, the same bytes as rclpy's serialisation except that
padding is zero. A topic nobody subscribes is not published (re-counted every
``REFRESH_EVERY`` ticks), and with a bulk reader every message also goes into the bulk
feed (nodes/bulk.py).
"""

from __future__ import annotations

import operator
import struct
from typing import Any

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import FluidPressure, JointState
from std_msgs.msg import Float64, UInt8MultiArray

from hydrobench.io import samples as S
from hydrobench.io import topics as T
from hydrobench.nodes import bulk as B
from hydrobench.nodes.common import NS

CDR_LE = b'\x00\x01\x00\x00'
"""CDR encapsulation header, little endian."""
FLOAT64_CDR = struct.Struct('<4sd')
FLUID_PRESSURE_CDR = struct.Struct('<4siII1s3xdd')
"""stamp, frame_id '' (length 1, NUL), pad to 8, fluid_pressure, variance."""
CLOCK_CDR = struct.Struct('<4siI')
REFRESH_EVERY = 100
"""Ticks between two counts of a sensor topic's subscribers."""


def joint_state_cdr(name: str) -> struct.Struct:
    """CDR layout of a one-joint JointState with empty frame_id: stamp and three doubles.

    Alignment counts from the end of the encapsulation header; padding bytes are zero.
    """
    fmt, pos = ['<4s', 'iI', 'I1s'], 13  # stamp, frame_id ''
    raw = len(name.encode()) + 1

    def align(size: int) -> None:
        nonlocal pos
        if pad := -pos % size:
            fmt.append(f'{pad}x')
            pos += pad

    align(4)
    fmt.append(f'II{raw}s')  # one name
    pos += 8 + raw
    for _ in range(3):  # position, velocity, effort: count 1 and a double
        align(4)
        fmt.append('I')
        pos += 4
        align(8)
        fmt.append('d')
        pos += 8
    return struct.Struct(''.join(fmt))


class SampleMessages:
    """The plant's sensor publishers, publishing CDR packed here (3-4x cheaper than messages).

    ``publish(sample, t_ns)`` sends every measurement of a Sample on the topics of io.samples
    (Float64: spool, flows; FluidPressure: pressures; JointState), stamped ``t_ns``; the
    bytes equal rclpy's serialisation except that padding is zero.
    """

    def __init__(self, node: Node, actuator: str, qos: QoSProfile) -> None:
        self.floats = [(node.create_publisher(Float64, topic, qos), field)
                       for topic, field in S.FLOAT_FIELDS]
        self.pressures = [(node.create_publisher(FluidPressure, topic, qos), field)
                          for topic, field in S.PRESSURE_FIELDS]
        self.joint_name = S.JOINT_NAMES[actuator].encode() + b'\x00'
        self.joint_struct = joint_state_cdr(S.JOINT_NAMES[actuator])
        self.joint = node.create_publisher(JointState, S.joint_topic(actuator), qos)
        self.last_joint = b''
        """The CDR of the last joint state published."""
        self.bulk_pub = node.create_publisher(UInt8MultiArray, B.BULK_TOPIC, qos)
        self.bulk = B.BulkBuffer()
        self.joint_slot = B.JOINT_SLOT
        # a tick's floats and pressures as bulk records in one pack: the arguments are a
        # template whose value fields are set by strided slices (see _publish_bulk)
        layouts = [*((slot, FLOAT64_CDR) for slot in range(len(self.floats))),
                   *((len(self.floats) + i, FLUID_PRESSURE_CDR)
                     for i in range(len(self.pressures)))]
        self._sensor_block = B.record_block(layouts)
        self._sensor_args: list[Any] = []
        for slot, layout in layouts:
            self._sensor_args += (slot, layout.size, CDR_LE, 0.0) if layout is FLOAT64_CDR \
                else (slot, layout.size, CDR_LE, 0, 0, 1, b'', 0.0, 0.0)
        self._float_values = operator.attrgetter(*(f for _, f in self.floats))
        self._pressure_values = operator.attrgetter(*(f for _, f in self.pressures))
        self.refresh()

    @property
    def sensor_publishers(self) -> list[Publisher]:
        """Every publisher except the joint state's and the bulk feed's."""
        return [p for p, _ in self.floats] + [p for p, _ in self.pressures]

    @property
    def publishers(self) -> list[Publisher]:
        """Every publisher, the bulk feed's and then the joint state's last."""
        return [*self.sensor_publishers, self.bulk_pub, self.joint]

    def refresh(self) -> None:
        """Re-read which sensor topics have subscribers (the others are not published) and
        whether the bulk feed has one."""
        self.active_floats = [(p, f) for p, f in self.floats if p.get_subscription_count()]
        self.active_pressures = [(p, f) for p, f in self.pressures
                                 if p.get_subscription_count()]
        self.active = {p for p, _ in (*self.active_floats, *self.active_pressures)}
        self.bulk_active = self.bulk_pub.get_subscription_count() > 0
        self._until_refresh = REFRESH_EVERY

    def publish(self, sample: Any, t_ns: int) -> None:
        """Publish ``sample`` stamped ``t_ns``; the joint state goes first (it is the trigger:
        the other topics go out while a controller computes its answer).

        A sensor topic nobody subscribes is skipped: with volatile durability its message
        would be dropped anyway. Subscribers are re-counted every REFRESH_EVERY ticks.
        With a bulk reader every message also goes into the bulk feed, sent every
        BULK_TICKS ticks (and by ``send_bulk``).
        """
        self._until_refresh -= 1
        if self._until_refresh <= 0:
            self.refresh()
        sec, nsec = divmod(t_ns, NS)
        joint = self.joint_struct.pack(
            CDR_LE, sec, nsec, 1, b'', 1, len(self.joint_name), self.joint_name,
            1, sample.position, 1, sample.velocity, 1, sample.effort)
        self.joint.publish(joint)
        self.last_joint = joint
        if self.bulk_active:
            self._publish_bulk(sample, sec, nsec, joint)
            return
        pack = FLOAT64_CDR.pack
        for pub, field in self.active_floats:
            pub.publish(pack(CDR_LE, getattr(sample, field)))
        pack = FLUID_PRESSURE_CDR.pack
        for pub, field in self.active_pressures:
            pub.publish(pack(CDR_LE, sec, nsec, 1, b'', getattr(sample, field), 0.0))

    def _publish_bulk(self, sample: Any, sec: int, nsec: int, joint: bytes) -> None:
        bulk = self.bulk
        bulk.add(self.joint_slot, joint)
        if self.active_floats or self.active_pressures:  # someone else reads them one by one
            cdrs = [FLOAT64_CDR.pack(CDR_LE, getattr(sample, field)) for _, field in self.floats]
            cdrs += [FLUID_PRESSURE_CDR.pack(CDR_LE, sec, nsec, 1, b'', getattr(sample, field),
                                             0.0) for _, field in self.pressures]
            for slot, cdr in enumerate(cdrs):
                bulk.add(slot, cdr)
            for (pub, _), cdr in zip((*self.floats, *self.pressures), cdrs, strict=True):
                if pub in self.active:
                    pub.publish(cdr)
        else:  # the same bytes, packed at once
            args, floats = self._sensor_args, 4 * len(self.floats)
            args[3:floats:4] = self._float_values(sample)
            args[floats + 3::9] = (sec,) * len(self.pressures)
            args[floats + 4::9] = (nsec,) * len(self.pressures)
            args[floats + 7::9] = self._pressure_values(sample)
            bulk.add_block(len(self.floats) + len(self.pressures), self._sensor_block.pack(*args))
        if bulk.end_tick():
            self.send_bulk()

    def send_bulk(self) -> None:
        """Publish the ticks held for the bulk feed (none: nothing)."""
        raw = self.bulk.take()
        if raw is not None:
            self.bulk_pub.publish(raw)


def clock_cdr(t_ns: int) -> bytes:
    """A rosgraph_msgs/Clock holding ``t_ns``, as CDR."""
    sec, nsec = divmod(t_ns, NS)
    return CLOCK_CDR.pack(CDR_LE, sec, nsec)


CLOCK_REFRESH_EVERY = 10
"""Ticks between two counts of /clock's subscribers."""


class ClockPublisher:
    """Lockstep /clock, published only while something subscribes: a publish nobody reads
    cost 12 us of a 300 us composed tick. Subscribers are counted at the first tick and
    every CLOCK_REFRESH_EVERY ticks, so one there at tick 0 gets every tick."""

    def __init__(self, node: Node, qos: QoSProfile) -> None:
        self.pub = node.create_publisher(ClockMsg, T.CLOCK_TOPIC.name, qos)
        self.subscribed = False
        self._until_refresh = 0

    def publish(self, t_ns: int) -> None:
        """Publish the time ``t_ns`` (ns) if /clock has a subscriber."""
        self._until_refresh -= 1
        if self._until_refresh <= 0:
            self.subscribed = self.pub.get_subscription_count() > 0
            self._until_refresh = CLOCK_REFRESH_EVERY
        if self.subscribed:
            self.pub.publish(clock_cdr(t_ns))
