"""Persistent graph workers (nodes/workers.py): one process runs composed graphs one after
another, each writing the bag a fresh ``--composed`` process writes; a stopped graph leaves
the worker serving, a killed worker is replaced."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from test_graph_support import POSITION_SERVO, raw_messages, run_graph, write_scenario

from hydrobench.config.scenario import load_scenario
from hydrobench.nodes.graph import Graph, node_env
from hydrobench.nodes.workers import GraphWorker

pytestmark = pytest.mark.ros


def _mcap(bag: Path) -> bytes:
    return next(bag.glob('*.mcap')).read_bytes()


def test_a_worker_runs_graphs_in_turn_with_the_bags_of_fresh_processes(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    path = write_scenario(tmp_path, POSITION_SERVO, 0.6, 'position_servo')
    scenario = load_scenario(path)
    fresh = tmp_path / 'fresh' / 'bag'
    result = run_graph(scenario, fresh, 'lockstep', tmp_path / 'fresh_logs', composed=True)
    assert set(result.returncodes.values()) == {0}
    worker = GraphWorker(node_env())
    try:
        pids = []
        for n in range(2):
            bag = tmp_path / f'worker{n}' / 'bag'
            graph = Graph(scenario, bag, 'lockstep', log_dir=tmp_path / f'logs{n}',
                          worker=worker)
            graph.start()
            pids.append(graph.procs['plant'].pid)
            assert graph.wait(timeout=120).returncodes == {'plant': 0}
            graph.close()
            assert raw_messages(bag) == raw_messages(fresh)
            assert _mcap(bag) == _mcap(fresh)
            assert 'scenario done at tick 600' in (tmp_path / f'logs{n}' / 'graph.log').read_text()
        assert pids[0] == pids[1]  # one process, imported once
    finally:
        worker.close()


def test_a_stopped_graph_leaves_the_worker_and_a_killed_one_is_replaced(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    path = write_scenario(tmp_path, POSITION_SERVO, 20.0, 'position_servo')
    scenario = load_scenario(path)
    worker = GraphWorker(node_env())
    try:
        pids = []
        for n, how in enumerate(('stop', 'kill', 'stop')):
            logs = tmp_path / f'logs{n}'
            graph = Graph(scenario, tmp_path / f'bag{n}', 'lockstep', log_dir=logs,
                          worker=worker)
            graph.start()
            proc = graph.procs['plant']
            pids.append(proc.pid)
            deadline = time.monotonic() + 60
            while 'graph connected: tick 0' not in (logs / 'graph.log').read_text():
                assert time.monotonic() < deadline and proc.poll() is None
                time.sleep(0.05)
            if how == 'stop':  # SIGINT: the graph ends in order, the bag is closed
                graph.stop()
                assert proc.returncode == 0
                assert (tmp_path / f'bag{n}' / 'metadata.yaml').exists()
            else:
                proc.kill()
                assert proc.wait(10) < 0
            graph.close()
        assert pids[0] == pids[1] != pids[2]
    finally:
        worker.close()
