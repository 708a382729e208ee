"""Benchmark of what a user waits for before anything happens: ``hydrobench --help`` and a
whole-process ``hydrobench simulate`` of open_loop_step (6 s simulated, bag written).

Baselines, run in the same benchmark: the bare interpreter of the same venv
(``python -c pass``) and ``python -c "import numpy"``; for where simulate's time would go
without the ahead-of-time compiled solver (``hydrobench compile``, built here first if it
is missing), the whole-process imports of numba and scipy.optimize, and the same simulate
with ``HYDROBENCH_AOT=0`` (numba's JIT kernels from its cache). Every command runs
``--repeat`` times, the commands interleaved round by round after one warm-up round (which
fills the kernel, message-definition and rest-state caches); the best (shortest) wall time
of each is reported, since other load only ever adds time. The commands run with Python's
bytecode cache, as an installed package does, kept in a private ``PYTHONPYCACHEPREFIX`` (so
even under ``PYTHONDONTWRITEBYTECODE=1`` hydrobench's own modules are not compiled anew each
start); ``--as-is`` keeps the caller's environment instead. Targets (issue 13): --help
<= 0.15 s, simulate <= 0.4 s.

``--phases`` also splits a simulate process into its phases (imports, loading the solver
library, and the run itself with its bag), each the best over the rounds, in a process set
up as the command sets up its own (``cli.main.tune_process``: the collector's
thresholds, ``OPENBLAS_THREAD_TIMEOUT``); a baseline row imports numpy with that timeout.

Run: python benchmarks/bench_startup.py [--repeat 7] [--as-is] [--phases]
"""

from __future__ import annotations

import argparse
import ast
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import summary  # noqa: E402


def best_walls(cases: list[list[str]], repeat: int, env: dict[str, str]) -> list[float]:
    """Best wall time (s) of each command over ``repeat`` interleaved rounds after a warm-up."""
    for cmd in cases:
        subprocess.run(cmd, check=True, capture_output=True, cwd=REPO, env=env)
    best = [float('inf')] * len(cases)
    for _ in range(repeat):
        for i, cmd in enumerate(cases):
            start = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, cwd=REPO, env=env)
            best[i] = min(best[i], time.perf_counter() - start)
    return best


PHASES = '''
import sys, time
start = time.perf_counter()
marks = [('python', start)]
def mark(name):
    marks.append((name, time.perf_counter()))
from hydrobench.cli.main import tune_process
tune_process('simulate')  # as the command sets up its process
import numpy; mark('numpy')
from hydrobench.simulation.runs import simulate; mark('hydrobench')
from hydrobench.solver import aot
assert aot.using_library(), 'no solver library: run hydrobench compile'
mark('library')
simulate(sys.argv[1], bag=sys.argv[2], overwrite=True); mark('simulate')
simulate(sys.argv[1]); mark('again')
assert 'numba' not in sys.modules
print(repr([(n, t - start) for n, t in marks]))
'''
"""A simulate process split by phase (run with ``python -c PHASES scenario bag``)."""
PHASE_NAMES = {
    'python': 'interpreter start (python -c pass)',
    'numpy': 'import numpy',
    'hydrobench': 'import hydrobench (simulate; no numba, no rosbags yet)',
    'library': 'load the ahead-of-time solver library',
    'simulate': 'simulate(): scenario, plant at rest (cached), run, bag (rosbags imported '
                'and the bag opened while the first chunks integrate)',
    'again': '(after: the same simulate() again, no bag)',
}


def phases(repeat: int, env: dict[str, str], bag: Path, bare: float) -> list[tuple[str, float]]:
    """Best duration (s) of each phase of a simulate process over ``repeat`` runs."""
    best: dict[str, float] = {}
    for _ in range(repeat + 1):
        out = subprocess.run([sys.executable, '-c', PHASES, 'config/scenarios/open_loop_step.yaml',
                              str(bag)], check=True, capture_output=True, text=True, cwd=REPO,
                             env=env).stdout
        marks = ast.literal_eval(out.strip().splitlines()[-1])
        spans = {'python': bare}
        for (_, before), (name, after) in zip(marks, marks[1:], strict=False):
            spans[name] = after - before
        for name, seconds in spans.items():
            best[name] = min(best.get(name, float('inf')), seconds)
    return [(PHASE_NAMES[name], seconds) for name, seconds in best.items()]


def main() -> int:
    """Print the table and add the figures to the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=7)
    parser.add_argument('--as-is', action='store_true',
                        help="keep the caller's bytecode settings (no private cache)")
    parser.add_argument('--phases', action='store_true', help='split simulate by phase too')
    args = parser.parse_args()
    py = sys.executable
    exe = [py, '-m', 'hydrobench']
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ('python -c pass (baseline)', [py, '-c', 'pass'], None),
            ('python -c "import numpy" (baseline)', [py, '-c', 'import numpy'], None),
            ('the same, OPENBLAS_THREAD_TIMEOUT=4 as simulate sets it',
             ['env', 'OPENBLAS_THREAD_TIMEOUT=4', py, '-c', 'import numpy'], None),
            ('python -c "import numba"', [py, '-c', 'import numba'], None),
            ('python -c "import numba, scipy.optimize"',
             [py, '-c', 'import numba, scipy.optimize'], None),
            ('hydrobench --help', [*exe, '--help'], 0.15),
            ('hydrobench simulate open_loop_step', [
                *exe, 'simulate', 'config/scenarios/open_loop_step.yaml', '-o',
                str(Path(tmp) / 'bag'), '--overwrite', '--quiet'], 0.4),
            ('the same simulate with numba (HYDROBENCH_AOT=0)', [
                'env', 'HYDROBENCH_AOT=0', *exe, 'simulate',
                'config/scenarios/open_loop_step.yaml', '-o', str(Path(tmp) / 'jit'),
                '--overwrite', '--quiet'], None),
        ]
        subprocess.run([*exe, 'compile', '--quiet'], check=True, cwd=REPO)
        env = dict(os.environ)
        if not args.as_is:
            env.pop('PYTHONDONTWRITEBYTECODE', None)
            env['PYTHONPYCACHEPREFIX'] = str(Path(tmp) / 'pycache')
        walls = best_walls([cmd for _, cmd, _ in cases], args.repeat, env)
        bare, numpy = walls[0], walls[1]
        split = phases(args.repeat, env, Path(tmp) / 'bag', bare) if args.phases else []
    cached = 'as the caller runs' if args.as_is else 'with a bytecode cache'
    print(f'best of {args.repeat}, interleaved, {cached}\n'
          '| command | best wall s | x python -c pass | x import numpy | target |\n'
          '|---|---|---|---|---|')
    for (name, _, target), seconds in zip(cases, walls, strict=True):
        goal = '' if target is None else f'<= {target} s'
        print(f'| {name} | {seconds:.3f} | {seconds / bare:.2f} | {seconds / numpy:.2f} '
              f'| {goal} |')
        if target is not None:
            summary.add('startup', name, seconds, 's',
                        baseline=f'python -c pass {bare:.3f} s, import numpy {numpy:.3f} s',
                        ratio=seconds / bare, target=goal)
    if split:
        print(f'\nsimulate by phase (best of {args.repeat} each; the sum of bests is below the '
              'best whole)\n| phase | s |\n|---|---|')
        for name, seconds in split:
            print(f'| {name} | {seconds:.3f} |')
        print(f'| sum | {sum(s for _, s in split[:-1]):.3f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
