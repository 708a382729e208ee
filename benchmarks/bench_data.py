"""Benchmark of the data tools: import and compare of a long, fast, many-signal recording.

A synthetic bench recording (default 10 minutes at 1 kHz, 7 signals: command, spool,
pA, pB, pS, x, v) is written as a CSV export (semicolon, decimal comma, bar gauge, mm) and
as a MATLAB v5 file; then each step runs in its own fresh interpreter, so its wall time and
peak RSS (resource.getrusage) are its own:

* import of the CSV and of the .mat into a bench bag (``hydrobench import``),
* reading the bag back (our chunk reader, and rosbags' read_series_many for reference),
* ``hydrobench compare`` of the bag against the CSV (metrics and JSON; then with the plot
  and the report), and ``hydrobench info``.

"step itself" is the peak minus the peak right after the imports, i.e. what the step
needed; a 1-minute run is measured too, so the growth per recorded minute can be read off.

Run: PYTHONPATH=. python benchmarks/bench_data.py [--minutes 10] [--rate 1000] [--json f]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

REPO = Path(__file__).resolve().parents[1]
P_ATM = 101325.0

MAPPING = """\
format: csv
csv: {delimiter: ';', decimal: ','}
time: {column: 't [s]', unit: s}
signals:
  command: {column: 'U [V]', unit: V}
  spool: {column: 'xv [V]', unit: V}
  p_a: {column: 'pA [bar]', unit: bar, pressure: gauge}
  p_b: {column: 'pB [bar]', unit: bar, pressure: gauge}
  p_supply: {column: 'pS [bar]', unit: bar, pressure: gauge}
  position: {column: 'x [mm]', unit: mm}
  velocity: {column: 'v [mm/s]', unit: mm/s}
"""

MAT_MAPPING = """\
format: mat
time: {column: t, unit: s}
signals:
  command: {column: u, unit: V}
  spool: {column: xv, unit: V}
  p_a: {column: pA, unit: bar, pressure: gauge}
  p_b: {column: pB, unit: bar, pressure: gauge}
  p_supply: {column: pS, unit: bar, pressure: gauge}
  position: {column: x, unit: mm}
  velocity: {column: v, unit: mm/s}
"""


def synthetic(minutes: float, rate: float) -> dict[str, np.ndarray]:
    """A plausible step-test recording: command steps, first-order responses, noise."""
    import numpy as np
    from scipy.signal import lfilter

    n = int(round(minutes * 60 * rate)) + 1
    t = np.arange(n) / rate
    rng = np.random.default_rng(1)
    level = rng.choice([-3.0, -1.0, 0.0, 1.0, 3.0], size=int(t[-1] // 5) + 2)
    u = level[(t // 5).astype(np.int64)]
    alpha = 1.0 - np.exp(-1.0 / (0.005 * rate))
    xv = lfilter([alpha], [1.0, alpha - 1.0], u, zi=[u[0] * (1 - alpha)])[0]
    v = 20.0 * xv + rng.normal(0, 0.2, n)
    x = 150.0 + np.cumsum(v) / rate
    x = 150.0 + 100.0 * np.sin(x / 100.0)
    p_a = 40.0 + 8.0 * xv + rng.normal(0, 0.3, n)
    p_b = 55.0 - 6.0 * xv + rng.normal(0, 0.3, n)
    p_s = 100.0 + rng.normal(0, 0.5, n)
    return {'t': t, 'u': u, 'xv': xv + rng.normal(0, 0.01, n), 'pA': p_a, 'pB': p_b,
            'pS': p_s, 'x': x, 'v': v}


def write_inputs(folder: Path, minutes: float, rate: float) -> dict[str, float]:
    """Write the CSV, its mapping, the .mat and its mapping; return the setup figures."""
    import numpy as np
    import scipy.io

    data = synthetic(minutes, rate)
    start = time.perf_counter()
    header = 't [s];U [V];xv [V];pA [bar];pB [bar];pS [bar];x [mm];v [mm/s]'
    table = np.column_stack([data[k] for k in ('t', 'u', 'xv', 'pA', 'pB', 'pS', 'x', 'v')])
    buf = io.StringIO()
    np.savetxt(buf, table, fmt='%.10g', delimiter=';')
    csv = folder / 'recording.csv'
    csv.write_text('# bench export\n' + header + '\n' + buf.getvalue().replace('.', ','))
    (folder / 'recording.yaml').write_text(MAPPING)
    scipy.io.savemat(folder / 'recording.mat', data)
    (folder / 'recording_mat.yaml').write_text(MAT_MAPPING)
    return {'samples': len(data['t']), 'csv_mib': csv.stat().st_size / 2**20,
            'write_inputs_s': time.perf_counter() - start}


def _cli(argv: list[str]) -> int:
    """Run a data subcommand through its argparse entry point, output discarded."""
    from hydrobench.cli import data as cli_data

    parser = argparse.ArgumentParser(prog='hydrobench')
    cli_data.register(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(argv)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return int(args.func(args))


def step(name: str, folder: Path, minutes: float, rate: float) -> dict[str, object]:
    """One benchmark step in this process; returns wall time and memory figures."""
    if name == 'write inputs':
        return write_inputs(folder, minutes, rate)
    from hydrobench.analysis import compare  # noqa: F401 - imports before the baseline
    from hydrobench.cli import data as cli_data  # noqa: F401
    from hydrobench.io import bag, measurements  # noqa: F401

    base_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    csv, mapping = folder / 'recording.csv', folder / 'recording.yaml'
    mat, mat_map = folder / 'recording.mat', folder / 'recording_mat.yaml'
    bagdir = folder / 'bag_csv'
    detail = ''
    start = time.perf_counter()
    if name == 'import csv':
        code = _cli(['import', str(csv), '--map', str(mapping), '-o', str(bagdir),
                     '--overwrite'])
        detail = f'{measurements.bag_info(bagdir).messages} messages written'
    elif name == 'import mat':
        code = _cli(['import', str(mat), '--map', str(mat_map), '-o', str(folder / 'bag_mat'),
                     '--overwrite'])
    elif name == 'read bag (hydrobench)':
        run = measurements.read_measurement(bagdir)
        code = 0
        detail = f'{sum(len(s) for s in run.signals.values())} samples'
    elif name == 'read bag (rosbags read_series_many)':
        requests = [('/bench/valve/command', None), ('/bench/valve/spool', None),
                    ('/bench/pressure/a', None), ('/bench/pressure/b', None),
                    ('/bench/pressure/supply', None),
                    ('/bench/cylinder/joint_state', 'position'),
                    ('/bench/cylinder/joint_state', 'velocity')]
        got = bag.read_series_many(bagdir, requests)
        code = 0
        detail = f'{sum(len(v[0]) for v in got.values())} samples'
    elif name == 'compare bag vs csv (json)':
        code = _cli(['compare', str(bagdir), str(csv), '--map-cand', str(mapping), '--json'])
    elif name == 'compare + plot + report':
        code = _cli(['compare', str(bagdir), str(csv), '--map-cand', str(mapping),
                     '--report', str(folder / 'report' / 'report.md')])
    elif name == 'info':
        code = _cli(['info', str(bagdir)])
    else:
        raise SystemExit(f'unknown step {name!r}')
    wall = time.perf_counter() - start
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {'step': name, 'exit': code, 'wall_s': wall, 'peak_rss_mib': peak_kib / 1024,
            'start_rss_mib': base_kib / 1024, 'rss_over_start_mib': (peak_kib - base_kib) / 1024,
            'detail': detail}


STEPS = ('import csv', 'import mat', 'read bag (hydrobench)',
         'read bag (rosbags read_series_many)', 'compare bag vs csv (json)',
         'compare + plot + report', 'info')


def _child(name: str, folder: Path, minutes: float, rate: float) -> dict[str, object]:
    """Run one step in a fresh interpreter (this process stays small, so the child's
    getrusage peak, which Linux carries over from the parent at fork, is its own)."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), os.environ.get('PYTHONPATH', '')])}
    out = subprocess.run([sys.executable, __file__, '--step', name, '--dir', str(folder),
                          '--minutes', str(minutes), '--rate', str(rate)],
                         capture_output=True, text=True, env=env, check=False)
    if out.returncode != 0:
        raise SystemExit(f'step {name!r} failed:\n{out.stderr}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    """Write the inputs, run every step in a child process, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz')
    parser.add_argument('--json', help='write the figures here')
    parser.add_argument('--step', help=argparse.SUPPRESS)
    parser.add_argument('--dir', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.step:
        print(json.dumps(step(args.step, Path(args.dir), args.minutes, args.rate)))
        return 0
    figures: dict[str, object] = {}
    for minutes in dict.fromkeys((1.0, args.minutes)):
        with tempfile.TemporaryDirectory(prefix='bench_data_') as tmp:
            folder = Path(tmp)
            setup = _child('write inputs', folder, minutes, args.rate)
            rows = [_child(name, folder, minutes, args.rate) for name in STEPS]
        figures[f'{minutes:g} min'] = {'setup': setup, 'steps': rows}
        print(f'\n{minutes:g} min at {args.rate:g} Hz, 7 signals: {setup["samples"]} samples '
              f'per signal, CSV {setup["csv_mib"]:.1f} MiB (written in '
              f'{setup["write_inputs_s"]:.1f} s)')
        print(f'{"step":38s} {"wall s":>7s} {"peak RSS MiB":>13s} {"after imports":>14s} '
              f'{"step itself":>12s}  detail')
        for r in rows:
            flag = '' if r['exit'] in (0, 1) else f'  EXIT {r["exit"]}'
            print(f'{r["step"]:38s} {r["wall_s"]:7.2f} {r["peak_rss_mib"]:13.0f} '
                  f'{r["start_rss_mib"]:14.0f} {r["rss_over_start_mib"]:12.0f}  '
                  f'{r["detail"]}{flag}')
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
