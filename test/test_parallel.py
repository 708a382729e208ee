"""Studies spread over processes and a Dask cluster give the serial result exactly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import sensitivity as S
from hydrobench.analysis.parallel import Workers, evaluate_many
from hydrobench.config.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
STEP = REPO / 'config' / 'scenarios' / 'open_loop_step.yaml'
KEYS = ['valve.tau', 'fluid.bulk_modulus']


def _square(x: float) -> float:
    return x * x + os.getpid() * 0.0


@pytest.fixture(scope='module')
def model() -> S.ScenarioModel:
    scenario = load_scenario(STEP)
    return S.scenario_model(scenario, KEYS, S.MetricSpec.parse('position:final'),
                            method='adaptive')


@pytest.fixture(scope='module')
def nominal(model: S.ScenarioModel) -> np.ndarray:
    return np.array([S.get_parameter(model.scenario.bench, k) for k in KEYS])


def test_pool_keeps_the_order_and_counts_progress() -> None:
    seen = []
    out = evaluate_many(_square, list(range(7)), Workers(jobs=2),
                        progress=lambda done, total: seen.append((done, total)))
    assert out == [i * i for i in range(7)]
    assert seen[-1] == (7, 7) and len(seen) == 7


def test_one_at_a_time_in_two_processes_equals_serial(model: S.ScenarioModel,
                                                      nominal: np.ndarray) -> None:
    serial = S.one_at_a_time(model, KEYS, nominal, delta=0.1)
    pooled = S.one_at_a_time(model, KEYS, nominal, delta=0.1, workers=Workers(jobs=2))
    assert pooled.metric_nominal == serial.metric_nominal
    np.testing.assert_array_equal(pooled.low, serial.low)
    np.testing.assert_array_equal(pooled.high, serial.high)
    direct = model(nominal * np.array([1.1, 1.0]))
    assert serial.high[0] == direct


def test_morris_on_a_local_dask_cluster_equals_serial(model: S.ScenarioModel,
                                                      nominal: np.ndarray) -> None:
    distributed = pytest.importorskip('distributed')
    serial = S.morris(model, KEYS, nominal, trajectories=2, spread=0.2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host='127.0.0.1', dashboard_address=None) as cluster:
        spread = S.morris(model, KEYS, nominal, trajectories=2, spread=0.2,
                          workers=Workers(dask=cluster.scheduler_address))
    assert spread.runs == serial.runs
    for name, values in serial.measures.items():
        np.testing.assert_array_equal(spread.measures[name], values)


def test_workers_need_at_least_one_job() -> None:
    with pytest.raises(AnalysisError, match='at least 1'):
        Workers(jobs=0)


def test_unreachable_scheduler_is_one_line(tmp_path: Path) -> None:
    env = {**os.environ, 'HYDROBENCH_DASK_TIMEOUT': '1'}
    done = subprocess.run(
        [sys.executable, '-m', 'hydrobench', 'sensitivity', str(STEP), '--params', 'valve.tau',
         '--metric', 'position:final', '--method', 'none', '--dask', 'tcp://127.0.0.1:9'],
        capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert done.stderr.startswith('hydrobench: error: --dask tcp://127.0.0.1:9')
    assert 'Traceback' not in done.stderr
