"""A controller that knows only the topic contract closes the loop through the graph."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_graph_support import (
    POSITION_SERVO,
    assert_equals_offline,
    dump_logs,
    offline,
    series,
    start_graph,
    stop_foreign,
    write_scenario,
)

from hydrobench.config.scenario import load_scenario
from hydrobench.nodes.graph import GraphResult, node_env

pytestmark = pytest.mark.ros

FOREIGN = Path(__file__).with_name('foreign_controller.py')


def _run_with_foreign(tmp_path: Path, path: Path, mode: str,
                      options: list[str] | None = None) -> GraphResult:
    """Run the graph with the foreign controller (started first) into tmp_path/bag."""
    logs = tmp_path / 'logs'
    logs.mkdir(exist_ok=True)
    env = node_env()
    env.pop('PYTHONPATH', None)  # the foreign controller must not need hydrobench
    with (logs.parent / 'foreign.log').open('wb') as out:
        foreign = subprocess.Popen([sys.executable, str(FOREIGN), '200', *(options or [])],
                                   env=env, stdout=out, stderr=subprocess.STDOUT)
        graph = start_graph(load_scenario(path), tmp_path / 'bag', mode, logs,
                            external_controller=True)
        try:
            return graph.wait(120)
        except Exception as exc:
            raise AssertionError(f'{exc}\n{dump_logs(logs)}') from exc
        finally:
            graph.close()
            stop_foreign(foreign)



def test_foreign_controller_closes_the_loop(ros_env: dict[str, str], tmp_path: Path) -> None:
    """In real time a foreign controller closes the loop: the rod follows the setpoint's
    step up and back down. How well it follows depends on the machine: a plain rclpy
    controller that falls behind the 1 kHz joint states works through its queue (depth
    100), so its commands answer states up to 0.1 s old and a P loop overshoots more. The
    control quality is checked in lockstep, exactly (the test below)."""
    source = FOREIGN.read_text()
    imported = {line.split()[1].split('.')[0] for line in source.splitlines()
                if line.startswith(('import ', 'from '))}
    assert imported <= {'__future__', 'sys', 'rclpy', 'std_msgs', 'sensor_msgs'}

    path = write_scenario(tmp_path, POSITION_SERVO, 2.0, 'position_servo')
    bag = tmp_path / 'bag'
    result = _run_with_foreign(tmp_path, path, 'realtime')
    assert 'controller' not in result.returncodes
    t, x = series(bag, '/bench/cylinder/joint_state', 'position')
    rel = (t - t[0]) / 1e9
    assert abs(np.interp(0.25, rel, x) - 0.150) < 1e-3  # at rest before the step
    # the step up (0.3 s) and back (1.0 s): over the last 0.3 s of each, the rod is nearer
    # the setpoint than the other level
    up = x[(rel > 0.7) & (rel <= 1.0)]
    down = x[(rel > 1.7) & (rel <= 2.0)]
    assert up.size and down.size
    assert abs(up.mean() - 0.200) < abs(up.mean() - 0.150), up.mean()
    assert abs(down.mean() - 0.150) < abs(down.mean() - 0.200), down.mean()
    _, command = series(bag, '/bench/valve/command')
    assert np.max(command) > 5.0 and np.min(command) < -5.0  # it drove both ways
    print('foreign real time: mean position', up.mean(), down.mean())


@pytest.mark.parametrize('options', [[], ['--events', '--state-first']],
                         ids=['spin-setpoint-first', 'events-state-first'])
def test_naive_controller_gets_the_offline_result_in_lockstep(
        ros_env: dict[str, str], tmp_path: Path, options: list[str]) -> None:
    """A controller written the ordinary way (latest setpoint, one command per joint state,
    nothing of hydrobench) closes the loop in lockstep exactly as the offline run does: the
    graph delivers each tick's setpoint before its state. Both of rclpy's executors, the
    events executor also with the joint state subscribed first (it serves in arrival order).
    """
    path = write_scenario(tmp_path, POSITION_SERVO, 1.5, 'position_servo')
    bag = tmp_path / 'bag'
    logs = tmp_path / 'logs'
    result = _run_with_foreign(tmp_path, path, 'lockstep', options)
    assert set(result.returncodes) == {'plant', 'signal', 'recorder'}
    assert 'lockstep: no command' not in (logs / 'plant.log').read_text()
    assert_equals_offline(bag, path)  # position, pressures, command ... to 1e-9
    _, setpoint = series(bag, '/bench/setpoint')
    np.testing.assert_array_equal(setpoint, offline(path)['setpoint'])


@pytest.mark.parametrize('first', ['--skip-first', '--answer-first-late'])
def test_a_lost_or_late_first_command_is_asked_for_again(
        ros_env: dict[str, str], tmp_path: Path, first: str) -> None:
    """A controller whose first command is lost (it never answers the first state), or
    comes only after the next state, as when its process is starved while DDS matches:
    the plant sends tick 0's state again and takes one command for it (the last answer),
    so the run is still exactly the offline one (plant_prompt.py)."""
    path = write_scenario(tmp_path, POSITION_SERVO, 0.5, 'position_servo')
    bag = tmp_path / 'bag'
    result = _run_with_foreign(tmp_path, path, 'lockstep', [first])
    assert set(result.returncodes) == {'plant', 'signal', 'recorder'}
    log = (tmp_path / 'logs' / 'plant.log').read_text()
    answers = 2 if first == '--answer-first-late' else 1
    assert 'lockstep: tick 0 not answered' in log, log
    assert f'took the last of {answers} command(s)' in log, log
    assert 'lockstep: no command' not in log  # no tick ran on without its own
    assert_equals_offline(bag, path)
