"""Time to tick 0 of `hydrobench run`, N runs in a row.

Each run is `hydrobench run` of a short position servo (0.1 s) as a user starts it; the
time to tick 0 is from just before the launcher starts to the plant's log line
'graph connected: tick 0' (its ROS time stamp, the wall clock). The plant's own share, from
its 'waiting for' line (its node is built) to tick 0, is the handshake: DDS discovery and
matching. Reports the median, p95, max and the runs over 1 s.

    python tools/tick0_runs.py -n 100 [--mode lockstep|realtime] [--composed]
                               [--warm-up K] [--json F]

``--warm-up K`` (default 1) runs first K runs not counted, reported on their own line:
the first start after the package was installed (or the machine was idle a while) reads
the interpreter's, rclpy's and the compiled solver's libraries from disk, where later
starts find them in the page cache (session 10's one lockstep run over 1 s in 100 was
that first run).

The package's bytecode is compiled first (``compileall``), as a user's installed package
has it after its first run: where PYTHONDONTWRITEBYTECODE is set (this workplace sets it)
every start would otherwise compile the hydrobench modules it imports, some 0.1 s.

Exit status 0 when every run reached tick 0 within 1 s. docs/robustness.md has figures.
"""

from __future__ import annotations

import argparse
import compileall
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SCENARIO = f"""\
description: position servo, a short step (tick-0 timing)
bench: {REPO / 'config' / 'bench.yaml'}
circuit: position_servo
duration: 0.1 s
stimulus: {{kind: steps, initial: 150 mm, steps: [[0.05 s, 160 mm]]}}
controller: {{kp: 200}}
"""


def _stamp(log: str, text: str) -> float | None:
    """The ROS time (s) of the plant's first line in ``log`` containing ``text``."""
    for line in log.splitlines():
        if text in line and '[plant]: ' in line:
            return float(line.split('] [', 1)[1].split(']', 1)[0])
    return None


def one_run(tmp: Path, n: int, mode: str, composed: bool) -> dict[str, float | None]:
    """One run: seconds to tick 0 and the plant's handshake share (None if never)."""
    out, logs = tmp / f'bag{n}', tmp / f'logs{n}'
    cmd = [sys.executable, '-m', 'hydrobench.cli.main', 'run', str(tmp / 'servo.yaml'),
           '-o', str(out), f'--{mode}', '--log-dir', str(logs)]
    if composed:
        cmd.append('--composed')
    started = time.time()
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120,
                          check=False)
    log_file = logs / ('graph.log' if composed else 'plant.log')
    log = log_file.read_text(errors='replace') if log_file.exists() else ''
    tick0, waiting = _stamp(log, 'graph connected: tick 0'), _stamp(log, 'waiting for')
    return {'tick0_s': None if tick0 is None else tick0 - started,
            'handshake_s': None if tick0 is None or waiting is None else tick0 - waiting,
            'status': done.returncode}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('-n', '--runs', type=int, default=100)
    parser.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    parser.add_argument('--composed', action='store_true')
    parser.add_argument('--warm-up', type=int, default=1,
                        help='runs before the counted ones, reported apart')
    parser.add_argument('--json', type=Path, help='write every run here')
    args = parser.parse_args(argv)
    if args.composed and args.mode != 'lockstep':
        parser.error('a composed run is lockstep only (hydrobench run --composed)')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    compileall.compile_dir(REPO / 'hydrobench', quiet=1)
    runs = []
    with tempfile.TemporaryDirectory(prefix='tick0-') as tmp_name:
        tmp = Path(tmp_name)
        (tmp / 'servo.yaml').write_text(SCENARIO)
        for n in range(args.warm_up):
            warm = one_run(tmp, -1 - n, args.mode, args.composed)
            print(f'warm-up run {n}: {warm}', flush=True)
        for n in range(args.runs):
            run = one_run(tmp, n, args.mode, args.composed)
            run['load'] = round(os.getloadavg()[0], 2)
            runs.append(run)
            if run['tick0_s'] is None or run['tick0_s'] > 1.0 or run['status']:
                print(f'run {n}: {run}', flush=True)
    times = np.array([r['tick0_s'] for r in runs if r['tick0_s'] is not None])
    shakes = np.array([r['handshake_s'] for r in runs if r['handshake_s'] is not None])
    over = sum(1 for r in runs if r['tick0_s'] is None or r['tick0_s'] > 1.0)
    loads = [r['load'] for r in runs]
    if not times.size:
        print(f'{len(runs)} runs, none reached tick 0 (their status: '
              f'{sorted({r["status"] for r in runs})})')
        return 1
    print(f'{len(runs)} runs ({args.mode}{", composed" if args.composed else ""}), load '
          f'{min(loads):.1f}-{max(loads):.1f}: tick 0 after median {np.median(times):.3f} s, '
          f'p95 {np.percentile(times, 95):.3f} s, max {times.max():.3f} s; '
          f'handshake median {np.median(shakes):.3f} s, max {shakes.max():.3f} s; '
          f'{over} over 1 s, {int(np.sum(shakes > 1.0))} handshakes over 1 s')
    if args.json is not None:
        args.json.write_text(json.dumps(runs, indent=1))
    return 0 if over == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
