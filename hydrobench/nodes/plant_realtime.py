"""The plant node's real-time ticking: a tick thread sleeping to each deadline (plant.py).

A mixin of PlantNode (nodes/plant.py), which holds the state used here. A tick costs one
wake-up of this thread, not the executor's timer thread waking the spinning thread; the
lateness of every tick (wake-up less deadline) is measured, and every tick applies the
command that had arrived by its scheduled time.

The valve commands are taken by the tick thread too, at each tick, from a subscription of
a second node (``<plant>_commands``) that no executor spins: a command then costs no
wake-up of the executor's thread and no hand-over of the interpreter lock between the two
threads just before a deadline. Each keeps the time DDS received it, so a tick still
applies exactly the commands that had arrived by its scheduled time.
"""

from __future__ import annotations

import itertools
import threading
import time
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64

from hydrobench.io import topics as T
from hydrobench.nodes import common as C

CATCH_UP = 20
"""Real time: missed ticks published late (at most this many); beyond, they are skipped."""


class PlantRealtime:
    """Real-time ticks of the plant (see the module docstring)."""

    command_reader: Node | None = None

    def _command_reader(self, qos: QoSProfile) -> Any:
        """The valve-command subscription the tick thread reads (on a node never spun)."""
        self.command_reader = Node(f'{self.get_name()}_commands', namespace=self.get_namespace(),
                                   context=self.context, enable_rosout=False,
                                   start_parameter_services=False)
        return self.command_reader.create_subscription(
            Float64, T.VALVE_COMMAND.name, _unused, qos, raw=True)

    def _take_commands(self) -> None:
        """Hand every command received since the last tick to ``_on_command``, with the
        time DDS received it."""
        sub = self.command_sub
        try:
            with sub.handle:
                while (taken := sub.handle.take_message(sub.msg_type, True)) is not None:
                    raw, info = taken
                    self._on_command(raw, info.get('received_timestamp') or None)
        except InvalidHandle:  # destroyed at the end of the run
            return

    def destroy_node(self) -> None:
        """Destroy the command reader's node too."""
        if self.command_reader is not None:
            self.command_reader.destroy_node()
            self.command_reader = None
        super().destroy_node()  # type: ignore[misc]

    def _go_realtime(self) -> None:
        """Real time, in the tick thread before its first deadline: every thread (the
        executor's timer thread is new) to FIFO. Done inside tick 0, it made tick 1 late."""
        threads = self.realtime.apply()
        lead = self.realtime.lead()
        if self.realtime.error:
            self.get_logger().warning(
                f'realtime_priority {self.realtime.priority} not granted '
                f'({self.realtime.error}): normal scheduling, ticks may be late (grant '
                'CAP_SYS_NICE or an rtprio limit, or set realtime_priority:=0)')
        else:
            self.get_logger().info(f'SCHED_FIFO {self.realtime.priority} on {threads} threads, '
                                   f'{lead} for the tick thread')

    def _command_at(self, t_ns: int) -> float:
        """Real time: the last good command that had arrived by ``t_ns`` (ROS time).

        A tick applies what had arrived by its scheduled time, also when it runs late, so a
        late tick never takes a command from its future. A finite one feeds the watchdog
        with its arrival time (and ends a trip).
        """
        arrivals = self.arrivals
        while arrivals and arrivals[0][0] <= t_ns:
            arrived, self.rt_command, finite = arrivals.popleft()
            if finite:
                self.last_arrival_ns = arrived
                if self.watchdog_tripped:
                    self.watchdog_tripped = False
                    self.get_logger().info('valve commands are back')
        return self.rt_command

    def _tick_loop(self) -> None:
        """Real time, in the tick thread: sleep to each deadline, run the tick, repeat.

        Deadlines are on the monotonic clock, 1/rate apart; a tick that wakes later than a
        whole period leaves out the deadlines it missed (as an rcl timer does) and
        ``_tick`` publishes those ticks late. Ends when the run is over or stopped.
        """
        if self.realtime is not None:
            self._go_realtime()
        period = self.period_ns
        ros_minus_monotonic = self.get_clock().now().nanoseconds - time.monotonic_ns()
        deadline = time.monotonic_ns() + period
        while not self.finished and self.end_request is None:
            wait = deadline - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait / C.NS)
            woke = time.monotonic_ns()
            self._tick(deadline + ros_minus_monotonic, woke + ros_minus_monotonic)
            deadline += period * (1 + max(0, woke - deadline) // period)

    def _realtime_check(self) -> None:
        """Real time, in the executor: end the run the tick thread asked to end."""
        request = self.end_request  # stays set: the tick loop has left for good
        if isinstance(request, Exception):
            self._solver_failed(request)
        elif request is not None:
            self._complete()

    def _in_tick_thread(self) -> bool:
        return threading.get_ident() != self.executor_thread

    def _tick(self, expected: int, actual: int) -> None:
        """Real-time tick due at ROS time ``expected`` ns, woken at ``actual`` ns: publish
        the state at t_k, then advance to t_k+1.

        Ticks the loop missed (it leaves them out when late) are caught up here, published
        late with their own stamps, up to CATCH_UP of them; older ones are skipped
        (integrated over without publishing, each under the command it would have
        applied, through the watchdog). Every tick applies the command that had
        arrived by its scheduled time.
        """
        late = actual - expected
        if self.command_reader is not None:
            self._take_commands()
        if self.t0_ns is None:
            self.t0_ns = expected
        k = (expected - self.t0_ns + self.period_ns // 2) // self.period_ns
        if 0 <= self.final_tick < k:
            k = self.final_tick
        self.lateness.add(late)
        if late > self.period_ns:
            self.ticks_late += 1
            self.window_late += 1
        if k < self.k:
            return
        if k - self.k > CATCH_UP:
            self.ticks_skipped += k - CATCH_UP - self.k
            if not self._skip_to(k - CATCH_UP):
                return
            self.k = k - CATCH_UP
        self.ticks_caught_up += k - self.k
        while self.k <= k:
            j = self.k
            self._publish_tick(j)
            if j == self.final_tick:
                self._complete()
                return
            t_j = self.t0_ns + j * self.period_ns
            command = self._held_command(t_j, self._command_at(t_j))
            if not self._advance_to(j + 1, command):
                return
            self.k = j + 1
        if self.diagnostics_due:
            self.diagnostics_due = False
            self._publish_diagnostics()

    def _skip_to(self, target: int) -> bool:
        """Real time: integrate from tick ``self.k`` to ``target`` without publishing (the
        ticks skipped after a stall), each under the command it would have applied: what
        had arrived by its scheduled time, through the watchdog. Runs of ticks under one
        command are one advance. False if the solver failed."""
        ticks = range(self.k, target)
        commands = [self._held_command(t_j, self._command_at(t_j))
                    for t_j in (self.t0_ns + j * self.period_ns for j in ticks)]
        end = self.k
        for command, run in itertools.groupby(commands):
            end += sum(1 for _ in run)
            if not self._advance_to(end, command):
                return False
        return True


def _unused(raw: bytes) -> None:
    """The command reader's callback: never called, as no executor spins its node."""
