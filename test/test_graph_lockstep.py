"""The node graph in lockstep: the same bag as the offline run, and the same bag every run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_graph_support import (
    OPEN_LOOP,
    POSITION_SERVO,
    REPO,
    SERIES,
    offline,
    raw_messages,
    relative_error,
    run_graph,
    series,
    write_scenario,
)

from hydrobench.config.scenario import load_scenario
from hydrobench.graph import node_env
from hydrobench.io.bag import read_bag

pytestmark = pytest.mark.ros


def _assert_equals_offline(bag: Path, scenario_file: Path) -> None:
    recording = offline(scenario_file)
    t_ref = np.round(recording['time'] * 1e9).astype(np.int64)
    for topic, field, column in SERIES:
        t, v = series(bag, topic, field)
        assert len(t) == len(t_ref), f'{topic}: {len(t)} samples, offline {len(t_ref)}'
        np.testing.assert_array_equal(t, t_ref, err_msg=topic)
        assert relative_error(v, recording[column]) <= 1e-9, topic


def test_open_loop_step_lockstep_equals_offline(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    path = write_scenario(tmp_path, OPEN_LOOP, 5.0, 'open_loop_step')
    bag = tmp_path / 'bag'
    result = run_graph(load_scenario(path), bag, 'lockstep', tmp_path / 'logs')
    assert result.returncodes == {'recorder': 0, 'signal': 0, 'plant': 0}
    _assert_equals_offline(bag, path)
    topics = {topic for topic, _, _, _ in read_bag(bag)}
    assert '/bench/setpoint' not in topics and '/clock' not in topics


def test_position_servo_lockstep_is_deterministic(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    path = write_scenario(tmp_path, POSITION_SERVO, 1.5, 'position_servo')
    scenario = load_scenario(path)
    bags = []
    for i in range(2):
        bag = tmp_path / f'run{i}' / 'bag'  # the same name: the file records it
        result = run_graph(scenario, bag, 'lockstep', tmp_path / f'logs{i}')
        assert set(result.returncodes.values()) == {0}
        assert 'controller' in result.returncodes
        bags.append(bag)
    # identical bags: every message, its log time, its CDR bytes and its place in the file
    runs = [raw_messages(b) for b in bags]
    assert len(runs[0]) == len(runs[1]) == 12 * 1501
    assert runs[0] == runs[1]
    mcaps = [next(b.glob('*.mcap')).read_bytes() for b in bags]
    assert mcaps[0] == mcaps[1]
    assert (bags[0] / 'metadata.yaml').read_text() == (bags[1] / 'metadata.yaml').read_text()
    _assert_equals_offline(bags[0], path)
    t, setpoint = series(bags[0], '/bench/setpoint')
    np.testing.assert_array_equal(setpoint, offline(path)['setpoint'])


def test_run_bad_scenario_is_one_line_and_exit_2(ros_env: dict[str, str],
                                                 tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text(f'bench: {REPO / "config" / "bench.yaml"}\ncircuit: nowhere\nduration: 1 s\n')
    proc = subprocess.run(
        [sys.executable, '-m', 'hydrobench.cli', 'run', str(bad), '-o', str(tmp_path / 'b')],
        capture_output=True, text=True, env=node_env(), timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith('hydrobench: error: ') and 'Traceback' not in proc.stderr
    assert not (tmp_path / 'b').exists()


@pytest.mark.parametrize('ros_args', [
    ['-p', 'scenario:=/nonexistent.yaml'],
    ['-p', 'scenario:=' + str(REPO / 'config/scenarios/open_loop_step.yaml'),
     '-p', 'clock_mode:=sometimes'],
    ['-p', 'scenario:=' + str(REPO / 'config/scenarios/open_loop_step.yaml'),
     '-p', 'rate:=fast'],
])
def test_node_bad_parameters_exit_2(ros_env: dict[str, str], ros_args: list[str]) -> None:
    proc = subprocess.run(
        [sys.executable, '-m', 'hydrobench.cli', 'node', 'plant', '--ros-args', *ros_args],
        capture_output=True, text=True, env=node_env(), timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert 'plant: error: ' in proc.stderr and 'Traceback' not in proc.stderr
