"""Benchmark of what a user waits for before anything happens: ``hydrobench --help`` and a
whole-process ``hydrobench simulate`` of open_loop_step (6 s simulated, bag written).

The baseline, run in the same benchmark, is the bare interpreter (``python -c pass``) of the
same venv. Each command runs ``--repeat`` times after one warm-up run (which fills the
kernel cache); the median wall time is reported. Targets (issue 13): --help <= 0.15 s,
simulate <= 0.4 s.

Run: python benchmarks/bench_startup.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import summary  # noqa: E402


def wall(cmd: list[str], repeat: int) -> float:
    """Median wall time (s) of ``cmd`` over ``repeat`` runs after a warm-up."""
    subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=REPO)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> int:
    """Print the table and add the figures to the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=7)
    args = parser.parse_args()
    exe = [sys.executable, '-m', 'hydrobench']
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ('bare interpreter (baseline)', [sys.executable, '-c', 'pass'], None),
            ('hydrobench --help', [*exe, '--help'], 0.15),
            ('hydrobench simulate open_loop_step', [
                *exe, 'simulate', 'config/scenarios/open_loop_step.yaml', '-o',
                str(Path(tmp) / 'bag'), '--overwrite', '--quiet'], 0.4),
        ]
        results = [(name, wall(cmd, args.repeat), target) for name, cmd, target in cases]
    base = results[0][1]
    print('| command | median wall s | x bare interpreter | target |\n|---|---|---|---|')
    for name, seconds, target in results:
        goal = '' if target is None else f'<= {target} s'
        print(f'| {name} | {seconds:.3f} | {seconds / base:.1f} | {goal} |')
        if target is not None:
            summary.add('startup', name, seconds, 's', baseline=f'python -c pass {base:.3f} s',
                        ratio=seconds / base, target=goal)
    return 0


if __name__ == '__main__':
    sys.exit(main())
