"""Benchmark of studies that outgrow one process: runs per second of a sensitivity design
(open_loop_step, 6 s simulated with the bench's fixed-step integrator as ``sensitivity``
runs it, metric position:final) at 1 and 2 workers, in a local
process pool (``--jobs``) and on a Dask LocalCluster (``--dask``, loopback only).

The baseline is the same design run serially in this process. Each pool is started (and
warmed with one run per worker) before its timing starts, as a long study amortises that.

Run: python benchmarks/bench_studies.py [--runs 24]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import summary  # noqa: E402

from hydrobench.analysis import sensitivity as S  # noqa: E402
from hydrobench.analysis.parallel import Workers, evaluate_many  # noqa: E402
from hydrobench.config.scenario import load_scenario  # noqa: E402

KEYS = ['valve.tau', 'fluid.bulk_modulus', 'cylinder.mass']


def rate(model: S.ScenarioModel, points: list[np.ndarray], workers: Workers) -> float:
    """Runs per second of ``points`` on ``workers`` (after a warm-up of two runs)."""
    evaluate_many(model, points[:2], workers)
    start = time.perf_counter()
    evaluate_many(model, points, workers)
    return len(points) / (time.perf_counter() - start)


def main() -> int:
    """Print runs per second and add them to the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=16)
    args = parser.parse_args()
    scenario = load_scenario(REPO / 'config' / 'scenarios' / 'open_loop_step.yaml')
    model = S.scenario_model(scenario, KEYS, S.MetricSpec.parse('position:final'))
    nominal = np.array([S.get_parameter(scenario.bench, k) for k in KEYS])
    rng = np.random.default_rng(1)
    points = [nominal * rng.uniform(0.8, 1.2, len(KEYS)) for _ in range(args.runs)]
    serial = rate(model, points, Workers())
    rows = [('serial, this process (baseline)', serial)]
    rows.append(('--jobs 2', rate(model, points, Workers(jobs=2))))
    from distributed import LocalCluster

    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host='127.0.0.1',
                          dashboard_address=None) as cluster:
            rows.append((f'--dask, {n} worker{"s" * (n > 1)}',
                         rate(model, points, Workers(dask=cluster.scheduler_address))))
    print('| workers | runs/s | x serial |\n|---|---|---|')
    for name, value in rows:
        print(f'| {name} | {value:.2f} | {value / serial:.2f} |')
        if name != rows[0][0]:
            summary.add('studies', f'sensitivity runs/s, {name}', value, 'runs/s',
                        baseline=f'serial {serial:.2f} runs/s', ratio=value / serial)
    return 0


if __name__ == '__main__':
    sys.exit(main())
