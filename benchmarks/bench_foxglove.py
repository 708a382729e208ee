"""What the live view costs the plant's tick thread, against the model's own tick.

Ticks at 1 kHz (sleeping to each deadline, as the plant does) for ``--duration`` s and
measures, in this process, the CPU time of this thread per tick (``time.thread_time_ns``:
time the thread was preempted, on a busy machine, does not count) of:

* nothing: what the timing itself costs;
* the model: ``Plant.advance`` one period and ``Plant.sample`` (the baseline);
* the plant's side of the live view (``LiveViewFeed.tick`` and ``.command``, 100 Hz by
  default) while a view process serves a Foxglove protocol client subscribed to every
  channel (test/foxglove_client.py, in its own process);
* for the design record, the server inside the plant: ``LiveView.tick`` and ``.command``
  (eleven SDK ``log`` calls) on the tick that is due.

The timed loop runs under SCHED_FIFO 50 as the plant's tick thread does (``--priority 0``:
normal scheduling). Not a test: ``python benchmarks/bench_foxglove.py --duration 5``. The
machine's load shows in the p99s; read the means, as ratios against the model's tick.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

PERIOD_NS = 1_000_000
COMMAND = b'\x00\x01\x00\x00' + np.float64(0.5).tobytes()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _client(port: int, seconds: float) -> subprocess.Popen[bytes]:
    code = ('import sys; sys.path.insert(0, sys.argv[1]); from foxglove_client import collect; '
            f"collect('ws://127.0.0.1:{port}', None, timeout={seconds}, connect_timeout=30)")
    return subprocess.Popen([sys.executable, '-c', code, str(REPO / 'test')])


PRIORITY = [50]
"""SCHED_FIFO priority of the timed loop, as the plant's (0: normal scheduling)."""


def _paced(duration: float, step: object) -> np.ndarray:
    """Call ``step(k)`` at 1 kHz for ``duration`` s; the cost of each call, us."""
    ticks = round(duration * 1e9 / PERIOD_NS)
    cost = np.empty(ticks)
    if PRIORITY[0]:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY[0]))
        except PermissionError:
            print(f'SCHED_FIFO {PRIORITY[0]} not granted: normal scheduling')
            PRIORITY[0] = 0
    try:
        deadline = time.monotonic_ns()
        for k in range(ticks):
            deadline += PERIOD_NS
            wait = deadline - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait / 1e9)
            start = time.thread_time_ns()
            step(k)
            cost[k] = (time.thread_time_ns() - start) / 1e3
    finally:
        if PRIORITY[0]:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return cost


def _summary(cost: np.ndarray) -> dict[str, float]:
    p50, p99 = np.percentile(cost, (50, 99))
    return {'mean_us': float(cost.mean()), 'p50_us': float(p50), 'p99_us': float(p99)}


def main() -> int:
    """Run the three measurements and print them with the ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=5.0, help='s per measurement')
    parser.add_argument('--rate', type=float, default=100.0, help='foxglove_rate, Hz')
    parser.add_argument('--json', help='also write the figures to this file')
    parser.add_argument('--priority', type=int, default=50,
                        help='SCHED_FIFO priority of the timed loop, as the plant (0: normal)')
    args = parser.parse_args()
    PRIORITY[0] = args.priority
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load
    from hydrobench.nodes.foxglove_view import FIELDS, LiveView, LiveViewFeed
    from hydrobench.simulation.plant import Plant

    plant = Plant(load(REPO / 'config' / 'bench.yaml', BENCH))
    plant.advance(PERIOD_NS / 1e9, 0.5)  # compile before timing

    def model(k: int) -> None:
        plant.advance((k + 2) * PERIOD_NS / 1e9, 0.5)
        plant.sample()

    sample = plant.sample()
    every = round(1e9 / args.rate) if args.rate else 0
    results = {'empty': _summary(_paced(args.duration, lambda k: None)),
               'model': _summary(_paced(args.duration, model))}

    port = _free_port()
    feed = LiveViewFeed(plant.actuator, '127.0.0.1', port, every_ns=every)
    client = _client(port, args.duration + 10)
    time.sleep(2.0)  # the client connects and subscribes

    def fed(k: int) -> None:
        feed.tick(sample, k * PERIOD_NS)
        feed.command(COMMAND, k * PERIOD_NS)

    results['feed'] = _summary(_paced(args.duration, fed))
    results['feed']['records_dropped'] = feed.dropped
    feed.close()
    client.wait(30)

    port = _free_port()
    view = LiveView(plant.actuator, '127.0.0.1', port)
    client = _client(port, args.duration + 10)
    time.sleep(2.0)
    values = [getattr(sample, f) for f in FIELDS]
    step = max(1, every // PERIOD_NS)

    def inside(k: int) -> None:
        if k % step == 0:
            view.tick(values, k * PERIOD_NS)
            view.command(COMMAND, k * PERIOD_NS)

    results['in_plant'] = _summary(_paced(args.duration, inside))
    view.close()
    client.wait(30)

    base = results['model']['mean_us']
    print(f"{'per tick':<40} {'mean':>9} {'p50':>9} {'p99':>9} {'mean / model':>13}")
    for key, name in (('empty', 'nothing (the timing itself)'),
                      ('model', 'model tick (advance + sample)'),
                      ('feed', f'live view feed ({args.rate:g} Hz)'),
                      ('in_plant', f'server inside the plant ({args.rate:g} Hz)')):
        r = results[key]
        print(f"{name:<40} {r['mean_us']:>7.2f}us {r['p50_us']:>7.2f}us {r['p99_us']:>7.1f}us "
              f"{r['mean_us'] / base:>13.3f}")
    print(json.dumps(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
