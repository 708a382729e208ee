"""Node-graph benchmark: `hydrobench run` start-up, lockstep speed and shutdown.

For position_servo and open_loop_step in lockstep (nodes in their own processes, and all in
one with ``--composed``), and position_servo in real time, one `hydrobench run` each (a
separate process, as a user runs it), with the node logs read for the times of the plant's
tick 0 and last tick and the recorder's closed bag:

* start-up: from starting `hydrobench run` to tick 0 (target <= 1 s);
* ticking: simulated time over the wall time from tick 0 to the last tick, as a multiple
  of real time (target >= 5x in lockstep);
* shutdown: from the last tick to the closed bag (target <= 0.5 s), and to the end of the
  `hydrobench run` process.

And `hydrobench hil config/hil/position_servo.yaml` (4 cases, 6.5 s simulated) serially and
with ``--jobs 2``: wall time over simulated time (target <= 1.25 with two jobs), the serial
run being the baseline.

The baseline of the graph runs, measured in the same benchmark run on the same DDS, is a
bare rclpy ping-pong between two processes (events executor, raw Float64): one lockstep
tick needs at least one such round trip (state out, command back), so ``tick / round
trip`` says how close to the transport's limit the graph runs.

Each graph run is repeated ``--repeat`` times, the cases interleaved round by round after
one warm-up round, and each figure is the median over the rounds (one run of a 2-core VM
varies by 0.3 s at start-up). The runs have Python's bytecode cache, as an installed
package has (pip and colcon compile it), kept in a private ``PYTHONPYCACHEPREFIX``: under
``PYTHONDONTWRITEBYTECODE=1`` every start would compile hydrobench's modules anew, which
cost the plant alone 0.13 s. Not a test: ``python benchmarks/bench_graph.py`` (DDS on
localhost, ROS_DOMAIN_ID from the environment or the process id).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

PING = """
import sys, time
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from std_msgs.msg import Float64
role, n = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node('bench_' + role)
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
raw = b'\\x00\\x01\\x00\\x00' + bytes(8)
executor = EventsExecutor()
done = Future()
out, back = ('/bench_graph/ping', '/bench_graph/pong')[::1 if role == 'ping' else -1]
pub = node.create_publisher(Float64, out, qos)
count = [0, 0.0]
def on_message(msg):
    if role == 'pong':
        pub.publish(msg)
        return
    count[0] += 1
    if count[0] == 1:
        count[1] = time.perf_counter()
    if count[0] <= n:
        pub.publish(raw)
    else:
        done.set_result(True)
sub = node.create_subscription(Float64, back, on_message, qos, raw=True)
executor.add_node(node)
if role == 'pong':  # until terminated (rclpy's SIGTERM handler shuts the context down)
    print('ready', flush=True)
    try:
        while not done.done() and rclpy.ok():
            executor.spin_until_future_complete(done, timeout_sec=0.2)
    except ExternalShutdownException:
        pass
else:
    while pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1:
        time.sleep(0.005)
    time.sleep(0.3)
    pub.publish(raw)
    executor.spin_until_future_complete(done, timeout_sec=60)
    print(json.dumps({'round_trips': n, 'seconds': time.perf_counter() - count[1]})
          if done.done() else '{}', flush=True)
"""

LOG_STAMP = re.compile(r'^\[\w+\] \[(\d+)\.(\d+)\] \[(\w+)\]: (.*)$')
EXIT = re.compile(r'exit: [\d.]+ s CPU, ([\d.]+) s since the process began')


def _phases(log_dir: Path) -> dict[str, dict[str, float]]:
    """Per node process: when it began and when its node was built (its first log line),
    wall times (s since the epoch); nodes in one process (composed) share the log."""
    found: dict[str, dict[str, float]] = {}
    for log in sorted(log_dir.glob('*.log')):
        for line in log.read_text().splitlines():
            match = LOG_STAMP.match(line)
            if not match:
                continue
            stamp = int(match[1]) + int(match[2]) / 10 ** len(match[2])
            node = found.setdefault(match[3], {})
            node.setdefault('built', stamp)
            if (done := EXIT.match(match[4])) is not None:
                node['began'] = stamp - float(done[1])
    return found


def ping_pong(n: int, env: dict[str, str]) -> float:
    """Mean round trip (s) of ``n`` ping-pongs between two rclpy processes."""
    script = 'import json\n' + PING
    pong = subprocess.Popen([sys.executable, '-c', script, 'pong', '0'], env=env,
                            stdout=subprocess.PIPE, text=True)
    try:
        pong.stdout.readline()
        ping = subprocess.run([sys.executable, '-c', script, 'ping', str(n)], env=env,
                              capture_output=True, text=True, timeout=120)
        result = json.loads(ping.stdout.strip().splitlines()[-1])
    finally:
        pong.terminate()
        pong.wait(10)
    return result['seconds'] / result['round_trips']


def _events(log_dir: Path) -> dict[str, float]:
    """Wall times (s since the epoch) of the log lines the figures need."""
    wanted = {'plant': ('graph connected: tick 0', 'scenario done'),
              'recorder': ('closed ',)}
    found: dict[str, float] = {}
    composed = log_dir / 'graph.log'
    for node, texts in wanted.items():
        log = composed if composed.exists() else log_dir / f'{node}.log'
        for line in log.read_text().splitlines():
            match = LOG_STAMP.match(line)
            if not match or match[3] != node:
                continue
            stamp = int(match[1]) + int(match[2]) / 10 ** len(match[2])
            for text in texts:
                if match[4].startswith(text) and text not in found:
                    found[text] = stamp
    return found


NODES = ('plant', 'signal', 'controller', 'recorder')


def graph_run(scenario: Path, mode: str, env: dict[str, str],
              composed: bool = False) -> dict[str, float]:
    """One ``hydrobench run``: start-up, ticking speed and shutdown figures."""
    from hydrobench.config.scenario import load_scenario

    loaded = load_scenario(scenario)
    with tempfile.TemporaryDirectory(prefix='bench_graph_') as tmp:
        logs = Path(tmp) / 'logs'
        cmd = [sys.executable, '-m', 'hydrobench.cli.main', 'run', str(scenario), '-o',
               str(Path(tmp) / 'bag'), f'--{mode}', '--log-dir', str(logs), '--timeout', '120',
               *(['--composed'] if composed else [])]
        start = time.time()
        # from REPO: `python -m` puts the working directory first on sys.path
        subprocess.run(cmd, env=env, check=True, capture_output=True, timeout=180, cwd=REPO)
        end = time.time()
        events = _events(logs)
        phases = _phases(logs)
    tick0, last, closed = (events['graph connected: tick 0'], events['scenario done'],
                           events['closed '])
    began = [p['began'] for p in phases.values() if 'began' in p]
    built = {name: p['built'] for name, p in phases.items() if name in NODES}
    split = {
        # the launcher: imports, loading the scenario, planning, starting the processes
        'launch_s': min(began) - start if began else float('nan'),
        # each node process: interpreter, imports, rclpy, the node (the plant: its model)
        **{f'built_{name}_s': t - (min(began) if began else start)
           for name, t in sorted(built.items())},
        # the last node built -> tick 0: DDS discovery and matching, the plant's check
        'connect_s': tick0 - max(built.values()),
    }
    return {
        'scenario': loaded.name, 'mode': mode + (' composed' if composed else ''),
        'simulated_s': loaded.duration,
        'wall_s': end - start,
        'start_to_tick0_s': tick0 - start,
        'ticking_x_real_time': loaded.duration / (last - tick0),
        'tick_ms': 1e3 * (last - tick0) / round(loaded.duration * loaded.rate),
        'last_tick_to_closed_bag_s': closed - last,
        'last_tick_to_exit_s': end - last,
        'start_phases_s': split,
    }


def _median_run(runs: list[dict]) -> dict:
    """The median of each figure (and of each start-up phase) over repeated runs of a case;
    ``start_to_tick0_all_s`` keeps every run's start-up."""
    first = runs[0]
    out = {k: (statistics.median(r[k] for r in runs) if isinstance(v, float) else v)
           for k, v in first.items() if k != 'start_phases_s'}
    out['start_phases_s'] = {k: statistics.median(r['start_phases_s'][k] for r in runs)
                             for k in first['start_phases_s']}
    out['start_to_tick0_all_s'] = [r['start_to_tick0_s'] for r in runs]
    return out


def hil_run(jobs: int, env: dict[str, str]) -> dict[str, float]:
    """The shipped HIL test file with ``jobs`` cases at a time: wall time and verdicts."""
    from hydrobench.hil.spec import load_test_file

    test_file = REPO / 'config' / 'hil' / 'position_servo.yaml'
    with tempfile.TemporaryDirectory(prefix='bench_hil_') as tmp:
        simulated = sum(c.duration for c in load_test_file(test_file, Path(tmp) / 'c').cases)
        start = time.monotonic()
        done = subprocess.run([sys.executable, '-m', 'hydrobench.cli.main', 'hil',
                               str(test_file), '-o', str(Path(tmp) / 'report'), '--json',
                               '--quiet', '--jobs', str(jobs)], env=env, capture_output=True,
                              text=True, timeout=600, cwd=REPO)
        wall = time.monotonic() - start
    verdict = json.loads(done.stdout)
    return {'jobs': jobs, 'simulated_s': simulated, 'wall_s': wall,
            'wall_over_simulated': wall / simulated,
            'passed': [c['passed'] for c in verdict['cases']]}


def _summarise(runs: list[dict], hil: list[dict], round_trip: float) -> None:
    """The headline figures for ``make bench``'s table (benchmarks/summary.py)."""
    import summary

    for r in runs:
        name = f"{r['scenario']} {r['mode']}"
        summary.add('graph', f'{name}: start -> tick 0 (median)', r['start_to_tick0_s'], 's',
                    target='<= 1 s')
        if r['mode'].startswith('lockstep'):
            summary.add('graph', f'{name}: once connected', r['ticking_x_real_time'],
                        'x real time', baseline=f'ping-pong {round_trip * 1e6:.0f} us',
                        ratio=r['tick_ms'] * 1e-3 / round_trip, target='>= 5x')
        summary.add('graph', f'{name}: last tick -> closed bag',
                    r['last_tick_to_closed_bag_s'], 's', target='<= 0.5 s')
    serial, parallel = hil
    summary.add('graph', 'hil --jobs 2, wall over simulated', parallel['wall_over_simulated'],
                'x', baseline=f"--jobs 1 {serial['wall_over_simulated']:.2f}x",
                ratio=serial['wall_s'] / parallel['wall_s'], target='<= 1.25x')


def main() -> int:
    """Run the baseline and the graph runs; print the table and the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--round-trips', type=int, default=3000, help='ping-pongs of the baseline')
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument('--repeat', type=int, default=5,
                        help='rounds of the graph runs after the warm-up (median reported)')
    args = parser.parse_args()
    from hydrobench.nodes.graph import node_env

    env = node_env()
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 80 + 20))
    env.pop('PYTHONDONTWRITEBYTECODE', None)
    scenarios = REPO / 'config' / 'scenarios'
    cases = [(scenarios / 'position_servo.yaml', 'lockstep', False),
             (scenarios / 'open_loop_step.yaml', 'lockstep', False),
             (scenarios / 'position_servo.yaml', 'lockstep', True),
             (scenarios / 'open_loop_step.yaml', 'lockstep', True),
             (scenarios / 'position_servo.yaml', 'realtime', False)]
    with tempfile.TemporaryDirectory(prefix='bench_graph_pyc_') as pycache:
        env['PYTHONPYCACHEPREFIX'] = pycache
        for scenario, mode, composed in cases:  # warm-up: bytecode and kernel caches
            graph_run(scenario, mode, env, composed=composed)
        load = os.getloadavg()
        rounds = [[graph_run(scenario, mode, env, composed=composed)
                   for scenario, mode, composed in cases] for _ in range(max(1, args.repeat))]
        round_trip = ping_pong(args.round_trips, env)
        hil = [hil_run(jobs, env) for jobs in (1, 2)]
    runs = [_median_run([r[i] for r in rounds]) for i in range(len(cases))]
    print(f'load average before the runs {load[0]:.2f}, after {os.getloadavg()[0]:.2f}')
    header = (f"{'run':<35} {'start->tick 0':>13} {'x real time':>11} {'tick':>9} "
              f"{'tick/RTT':>8} {'last->bag':>9} {'last->exit':>10} {'wall':>6}")
    print(f'median of {len(rounds)} rounds after a warm-up, with a bytecode cache; '
          f'start->tick 0 of each round: '
          + '; '.join(f"{r['scenario']} {r['mode']} " + ' '.join(
              f'{x:.2f}' for x in r['start_to_tick0_all_s']) for r in runs))
    print(f'baseline: rclpy ping-pong between two processes, {round_trip * 1e6:.0f} us '
          'per round trip')
    print(header)
    print('-' * len(header))
    for r in runs:
        ratio = r['tick_ms'] * 1e-3 / round_trip
        print(f"{r['scenario'] + ' ' + r['mode']:<35} {r['start_to_tick0_s']:>11.2f} s "
              f"{r['ticking_x_real_time']:>10.1f}x {r['tick_ms'] * 1e3:>6.0f} us "
              f"{ratio:>8.2f} {r['last_tick_to_closed_bag_s']:>7.2f} s "
              f"{r['last_tick_to_exit_s']:>8.2f} s {r['wall_s']:>5.1f}s")
    print('targets: start->tick 0 <= 1 s, lockstep >= 5x real time, last tick -> closed bag '
          '<= 0.5 s')
    print('start -> tick 0 in phases (s): launch = the launcher until the first node process '
          'began; built_<node> = from then to the node built; connect = the last node built '
          '-> tick 0')
    for r in runs:
        print(f"  {r['scenario'] + ' ' + r['mode']:<33} "
              + ' '.join(f'{k[:-2]} {v:.2f}' for k, v in r['start_phases_s'].items()))
    for h in hil:
        print(f"hil position_servo.yaml, --jobs {h['jobs']}: {h['wall_s']:.1f} s for "
              f"{h['simulated_s']:g} s simulated ({h['wall_over_simulated']:.2f}x; target "
              f"<= 1.25x with 2 jobs), verdicts {h['passed']}")
    _summarise(runs, hil, round_trip)
    result = {'round_trip_s': round_trip, 'runs': runs, 'hil': hil,
              'load_average': [load[0], os.getloadavg()[0]]}
    print(json.dumps(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
