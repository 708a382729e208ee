"""Real-time plant benchmark: tick lateness, late ticks, plant CPU and the round trip.

Runs the plant node in real time at 1 kHz for ``--duration`` s next to a second process
that answers every joint state with a valve command (the minimal controller), and reports:

* ticks later than one period, tick lateness p50/p99/max (the plant's own measured
  wake-up lateness, from /diagnostics);
* plant CPU as a share of one core: per 1 s window from the plant's own
  ``time.process_time`` (in /diagnostics), and over the whole process from ``os.times``;
* the state -> command round trip through the second process (the plant timestamps the
  publication of a state and the arrival of the next command).

The baseline, run in this process with the same scheduling, is a bare loop that sleeps to
each tick's deadline (no ROS, no model): its lateness is what the OS gives any 1 kHz
thread, so the plant's figures read as ratios against it.

Targets: no tick later than one period, p99 < 300 us, CPU < 30 %. Not a test: run it as
``python benchmarks/bench_realtime.py --duration 60`` (DDS stays on localhost) on a quiet
machine (it prints the load average before and after). The plant asks for SCHED_FIFO 50
as it does by default, its tick thread 51 (``--priority 0``: normal scheduling).

``--foxglove``: the plant runs twice, without the live view and then serving it
(``foxglove_port``) to a Foxglove protocol client that subscribes every channel before
tick 0 (``foxglove_wait``); both columns stand beside the bare loop's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

LOAD_QUIET = 1.3
"""A 1-minute load average above this (2 cores) says other work ran: repeat the run."""

SCENARIO = """\
description: real-time benchmark, valve held by the echo controller
bench: {bench}
circuit: open_loop
duration: {duration} s
rate: {rate} Hz
output_rate: {rate} Hz
stimulus: {{kind: steps, initial: 0 V}}
"""


def echo(out: str) -> int:
    """The second process: a command for every joint state; collects the plant's diagnostics."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    rclpy.init()
    node = rclpy.create_node('bench_echo')
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(Float64, '/bench/valve/command', qos)
    command = Float64(data=0.5)
    found: list[dict[str, str]] = []

    def on_state(msg: JointState) -> None:
        del msg
        pub.publish(command)

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == 'hydrobench: plant':
                found.append({kv.key: kv.value for kv in status.values})

    node.create_subscription(JointState, '/bench/cylinder/joint_state', on_state, qos)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        Path(out).write_text(json.dumps(found))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def baseline(duration: float, rate: float, priority: int) -> dict[str, float]:
    """A bare loop sleeping to each tick's deadline for ``duration`` s: its lateness figures."""
    import numpy as np

    period = round(1e9 / rate)
    ticks = round(duration * rate)
    lateness = np.empty(ticks, dtype=np.int64)
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            print(f'SCHED_FIFO {priority} not granted: the bare loop runs unprioritised')
            priority = 0
    try:
        deadline = time.monotonic_ns()
        for i in range(ticks):
            deadline += period
            wait = deadline - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait / 1e9)
            lateness[i] = time.monotonic_ns() - deadline
    finally:
        if priority:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    p50, p99 = np.percentile(lateness, (50, 99)) / 1e3
    return {
        'ticks': ticks,
        'ticks_late': int(np.count_nonzero(lateness > period)),
        'lateness_p50_us': float(p50),
        'lateness_p99_us': float(p99),
        'lateness_max_us': float(lateness.max() / 1e3),
    }


def client(url: str, duration: float, out: str) -> int:
    """The live view's client: every channel until the plant ends; message counts to ``out``."""
    sys.path.insert(0, str(REPO / 'test'))
    from foxglove_client import collect

    got = collect(url, None, timeout=duration + 120.0, connect_timeout=60.0)
    Path(out).write_text(json.dumps({t: len(m) for t, m in got.messages.items()}))
    return 0


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def run(duration: float, rate: float, priority: int, foxglove: bool = False
        ) -> dict[str, float]:
    """One benchmark run (``foxglove``: with the live view and a client); the figures."""
    from hydrobench.nodes.graph import node_command, node_env

    env = node_env()
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 80 + 20))
    with tempfile.TemporaryDirectory(prefix='bench_realtime_') as tmp:
        scenario = Path(tmp) / 'bench.yaml'
        scenario.write_text(SCENARIO.format(bench=REPO / 'config' / 'bench.yaml',
                                            duration=duration, rate=rate))
        diag_file = Path(tmp) / 'diagnostics.json'
        helper = subprocess.Popen([sys.executable, __file__, '--echo', str(diag_file)], env=env)
        params = ['-p', f'scenario:={scenario}', '-p', 'clock_mode:=realtime',
                  '-p', 'expect_subscribers:=1', '-p', 'expect_command_publishers:=1',
                  '-p', 'watchdog_timeout:=1.0',
                  '-p', f'realtime_priority:={priority}']
        viewer = None
        if foxglove:
            port = _free_port()
            params += ['-p', f'foxglove_port:={port}', '-p', 'foxglove_wait:=true']
            viewer = subprocess.Popen([sys.executable, __file__, '--client',
                                       f'ws://127.0.0.1:{port}', '--duration', str(duration),
                                       '--json', str(Path(tmp) / 'client.json')], env=env)
        before = os.times()
        start = time.monotonic()
        plant = subprocess.Popen(node_command('plant', ros_args=params), env=env, cwd=REPO)
        code = plant.wait()
        wall = time.monotonic() - start
        after = os.times()
        time.sleep(0.5)
        helper.send_signal(2)
        helper.wait(10)
        if code != 0:
            raise SystemExit(f'the plant failed with status {code}')
        diags = json.loads(diag_file.read_text())
        received = {}
        if viewer is not None:
            viewer.wait(60)
            received = json.loads((Path(tmp) / 'client.json').read_text())
    running = [d for d in diags if d.get('started') == 'True' and int(d['ticks_window']) > 0]
    final = diags[-1]
    cpu_windows = [float(d['cpu_percent']) for d in running[1:]]
    process_cpu = (after.children_user - before.children_user
                   + after.children_system - before.children_system)
    return {
        'duration_s': duration,
        'rate_hz': rate,
        'ticks': int(final['lateness_total_samples']),
        'ticks_late': int(final['ticks_late_total']),
        'ticks_skipped': int(final['ticks_skipped_total']),
        'lateness_p50_us': float(final['lateness_total_p50_us']),
        'lateness_p99_us': float(final['lateness_total_p99_us']),
        'lateness_max_us': float(final['lateness_total_max_us']),
        'lateness_window_max_us': [float(d['lateness_max_us']) for d in running],
        'cpu_percent_median': statistics.median(cpu_windows) if cpu_windows else float('nan'),
        'cpu_percent_max': max(cpu_windows) if cpu_windows else float('nan'),
        'cpu_percent_process': 100.0 * process_cpu / wall,
        'round_trip_p50_us': float(final['round_trip_total_p50_us']),
        'round_trip_p99_us': float(final['round_trip_total_p99_us']),
        'commands_received': int(final['commands_received']),
        'foxglove_messages_received': sum(received.values()),
    }


def table(figures: dict[str, float], bare: dict[str, float],
          view: dict[str, float] | None = None) -> str:
    """The plant's figures beside the bare loop's (and the live view run's), with targets."""
    if view is not None:
        return _view_table(figures, view, bare)

    def us(key: str) -> tuple[str, str]:
        return f'{figures[key]:.0f} us', f'{bare[key]:.0f} us'

    rows = [
        ('ticks', f"{figures['ticks']}", f"{bare['ticks']}", ''),
        ('ticks later than one period', f"{figures['ticks_late']}", f"{bare['ticks_late']}",
         '0'),
        ('ticks skipped', f"{figures['ticks_skipped']}", '', '0'),
        ('tick lateness p50', *us('lateness_p50_us'), ''),
        ('tick lateness p99', *us('lateness_p99_us'), '< 300 us'),
        ('tick lateness max', *us('lateness_max_us'), ''),
        ('plant CPU (median of 1 s windows)', f"{figures['cpu_percent_median']:.1f} %", '',
         '< 30 %'),
        ('plant CPU (whole process, os.times)', f"{figures['cpu_percent_process']:.1f} %", '',
         ''),
        ('state -> command round trip p50', f"{figures['round_trip_p50_us']:.0f} us", '', ''),
        ('state -> command round trip p99', f"{figures['round_trip_p99_us']:.0f} us", '', ''),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'figure':<{width}}  {'plant':>10}  {'bare loop':>10}  target",
             '-' * (width + 34)]
    lines += [f'{name:<{width}}  {value:>10}  {base:>10}  {target}'
              for name, value, base, target in rows]
    return '\n'.join(lines)


def _view_table(plain: dict[str, float], view: dict[str, float],
                bare: dict[str, float]) -> str:
    """Plant without view, plant with view and client, bare loop: one row per figure."""
    rows = [('ticks', 'ticks', '{:.0f}'), ('ticks later than one period', 'ticks_late', '{:.0f}'),
            ('ticks skipped', 'ticks_skipped', '{:.0f}'),
            ('tick lateness p50', 'lateness_p50_us', '{:.0f} us'),
            ('tick lateness p99', 'lateness_p99_us', '{:.0f} us'),
            ('tick lateness max', 'lateness_max_us', '{:.0f} us'),
            ('plant CPU (median of 1 s windows)', 'cpu_percent_median', '{:.1f} %'),
            ('plant CPU (whole process, os.times)', 'cpu_percent_process', '{:.1f} %'),
            ('state -> command round trip p50', 'round_trip_p50_us', '{:.0f} us'),
            ('state -> command round trip p99', 'round_trip_p99_us', '{:.0f} us'),
            ('live-view messages received', 'foxglove_messages_received', '{:.0f}')]
    width = max(len(r[0]) for r in rows)
    lines = [f"{'figure':<{width}}  {'no view':>10}  {'view+client':>11}  {'bare loop':>10}",
             '-' * (width + 39)]
    for name, key, fmt in rows:
        cells = [fmt.format(d[key]) if key in d else '' for d in (plain, view, bare)]
        lines.append(f'{name:<{width}}  {cells[0]:>10}  {cells[1]:>11}  {cells[2]:>10}')
    return '\n'.join(lines)


def _summarise(figures: dict[str, float], bare: dict[str, float]) -> None:
    """The headline figures for ``make bench``'s table (benchmarks/summary.py)."""
    import summary

    summary.add('realtime', 'plant ticks later than one period', figures['ticks_late'],
                'ticks', baseline=f"bare loop {bare['ticks_late']} ticks", target='0')
    summary.add('realtime', 'plant tick lateness p99', figures['lateness_p99_us'], 'us',
                baseline=f"bare loop {bare['lateness_p99_us']:.0f} us",
                ratio=figures['lateness_p99_us'] / bare['lateness_p99_us'],
                target='< 300 us')
    summary.add('realtime', 'plant CPU (median of 1 s windows)',
                figures['cpu_percent_median'], '%', target='< 30 %')


def main() -> int:
    """Parse the arguments, run, print the table and the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='run length, s')
    parser.add_argument('--rate', type=float, default=1000.0, help='tick rate, Hz')
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument('--priority', type=int, default=50,
                        help="the plant's SCHED_FIFO priority, as its realtime_priority "
                        'parameter (needs root or CAP_SYS_NICE; 0: normal scheduling)')
    parser.add_argument('--foxglove', action='store_true',
                        help='also run the plant serving the live view to a connected client')
    parser.add_argument('--echo', help=argparse.SUPPRESS)
    parser.add_argument('--client', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        return echo(args.echo)
    if args.client:
        return client(args.client, args.duration, args.json)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    load_before = os.getloadavg()[0]
    figures = run(args.duration, args.rate, args.priority)
    view = run(args.duration, args.rate, args.priority, foxglove=True) if args.foxglove else None
    # the bare loop at the plant's tick thread's priority: the same scheduling
    bare = baseline(args.duration, args.rate, min(args.priority + 1, 99) if args.priority else 0)
    load_after = os.getloadavg()[0]
    print(f'SCHED_FIFO {args.priority}' if args.priority else 'normal scheduling',
          f'(the plant\'s tick thread {args.priority + 1})' if args.priority else '',
          f'- load average (1 min) {load_before:.2f} before, {load_after:.2f} after'
          + (': not a quiet machine, repeat' if max(load_before, load_after) > LOAD_QUIET
             else ''))
    print(table(figures, bare, view))
    print('plant tick lateness max of each 1 s window, us:',
          ' '.join(f"{v:.0f}" for v in figures['lateness_window_max_us']))
    if view is not None:
        print('with the live view and a client:',
              ' '.join(f"{v:.0f}" for v in view['lateness_window_max_us']))
    _summarise(figures, bare)
    result = {'plant': figures, 'bare_loop': bare, 'priority': args.priority,
              'load_average': [load_before, load_after]}
    if view is not None:
        result['plant_live_view'] = view
    print(json.dumps(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
