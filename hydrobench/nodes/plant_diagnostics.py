"""The plant node's /diagnostics: timing, commands, watchdog, solver and CPU, once a second.

A mixin of PlantNode (nodes/plant.py), which holds the counters read here.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from hydrobench.nodes import common as C


class PlantDiagnostics:
    """Publishing the plant's DiagnosticArray (see the module docstring)."""

    def _diagnostics_timer(self) -> None:
        """Publish /diagnostics; while ticking in real time, leave it to the next tick.

        Done right after a tick's own work, the diagnostics use the slack before the next
        tick instead of landing, at an arbitrary phase, just before one and making it late.
        Catching threads started since for SCHED_FIFO stays here, in the executor: in the
        tick it cost 0.1-0.4 ms (listing /proc/self/task), a third of the diagnostics.
        """
        if self.realtime is not None and self.started:
            self.realtime.apply()
        if self.tick_thread is not None and not self.finished:
            self.diagnostics_due = True
        else:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        """One DiagnosticArray: timing, commands, watchdog, solver and CPU of the plant."""
        wall, cpu = time.monotonic(), time.process_time()
        cpu_share = (cpu - self.cpu_mark[1]) / max(wall - self.cpu_mark[0], 1e-9)
        self.cpu_mark = (wall, cpu)
        n, p50, p99, top = self.lateness.window()
        total_n, total_p50, total_p99, total_max = self.lateness.total()
        rt_n, rt_p50, rt_p99, rt_max = self.round_trip.window()
        rt_total = self.round_trip.total()
        rejected_now = self.rejected.count - self.window_rejected
        self.window_rejected = self.rejected.count
        status = DiagnosticStatus(name='hydrobench: plant', hardware_id='hydrobench')
        if self.solver_error:
            status.level, status.message = DiagnosticStatus.ERROR, 'solver failed'
        elif self.watchdog_tripped:
            status.level, status.message = DiagnosticStatus.WARN, 'no valve command: valve at 0 V'
        elif self.free_running:
            status.level, status.message = DiagnosticStatus.WARN, 'lockstep: commands missing'
        elif self.window_late or rejected_now:
            status.level = DiagnosticStatus.WARN
            status.message = 'late ticks' if self.window_late else 'rejected commands'
        elif not self.started:
            status.level, status.message = DiagnosticStatus.OK, 'waiting for the graph'
        else:
            status.level, status.message = DiagnosticStatus.OK, 'running'
        values = {
            'clock_mode': self.mode,
            'started': self.started,
            'tick': self.k,
            'sim_time_s': f'{self.plant.time:.6f}',
            'tick_rate_hz': f'{C.NS / self.period_ns:g}',
            'ticks_window': self.window_ticks,
            'lateness_p50_us': f'{p50:.1f}',
            'lateness_p99_us': f'{p99:.1f}',
            'lateness_max_us': f'{top:.1f}',
            'lateness_samples': n,
            'ticks_late_window': self.window_late,
            'ticks_late_total': self.ticks_late,
            'ticks_skipped_total': self.ticks_skipped,
            'ticks_caught_up_total': self.ticks_caught_up,
            'lateness_total_samples': total_n,
            'lateness_total_p50_us': f'{total_p50:.0f}',
            'lateness_total_p99_us': f'{total_p99:.0f}',
            'lateness_total_max_us': f'{total_max:.1f}',
            'round_trip_p50_us': f'{rt_p50:.1f}',
            'round_trip_p99_us': f'{rt_p99:.1f}',
            'round_trip_max_us': f'{rt_max:.1f}',
            'round_trip_samples': rt_n,
            'round_trip_total_p50_us': f'{rt_total[1]:.0f}',
            'round_trip_total_p99_us': f'{rt_total[2]:.0f}',
            'commands_received': self.received,
            'commands_rejected': self.rejected.count,
            'commands_clamped': self.clamped.count,
            'commands_missing': self.missing,
            'command_applied_v': f'{self.plant.command:.6g}',
            'watchdog': 'tripped' if self.watchdog_tripped else 'ok',
            'watchdog_trips': self.watchdog_trips,
            'watchdog_tripped_after_s': f'{self.watchdog_silence_ns / 1e9:.4f}',
            'solver': self.solver_error or 'ok',
            'cpu_percent': f'{100.0 * cpu_share:.1f}',
            'realtime_threads': 0 if self.realtime is None else len(self.realtime.done),
        }
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        if self.lockstep:
            C.set_stamp(array.header.stamp, self.k * self.period_ns)
        else:
            array.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(array)
        if self.view is not None:
            self.view.diagnostics(array, C.stamp_to_ns(array.header.stamp))
        self.window_ticks = 0
        self.window_late = 0
