"""Helpers of the node-graph tests (no tests here): scenarios, runs, bag reading."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.scenario import Scenario, load_scenario
from hydrobench.io.bag import read_bag, read_series
from hydrobench.nodes.graph import Graph, GraphResult
from hydrobench.simulation.offline import Recording, run

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / 'config' / 'bench.yaml'

OPEN_LOOP = """\
description: the slides' step, shortened to 5 s (both steps kept)
bench: {bench}
circuit: open_loop
duration: {duration} s
stimulus:
  kind: steps
  initial: 0 V
  steps: [[2.923 s, -2 V], [4.117 s, 0 V]]
"""

POSITION_SERVO = """\
description: position servo, a 50 mm step and back, shortened
bench: {bench}
circuit: position_servo
duration: {duration} s
stimulus: {{kind: steps, initial: 150 mm, steps: [[0.3 s, 200 mm], [1.0 s, 150 mm]]}}
controller: {{kp: 200}}
"""

LOWERING = """\
description: a 10 kN load held by a counterbalance valve in line A (damped pilot), lowered
bench: {bench}
circuit: open_loop
duration: {duration} s
bench_overrides:
  cylinder: {{initial_position: 250 mm, load_force: 10 kN}}
  lines:
    a:
      counterbalance: {{parameters: counterbalance_valve, pilot_orifice: 0.3 mm,
                        pilot_volume: 1 cm^3}}
stimulus: {{kind: steps, initial: 0 V, steps: [[0.1 s, -1.5 V]]}}
"""

SERIES = (
    ('/bench/pressure/a', None, 'p_a'),
    ('/bench/pressure/b', None, 'p_b'),
    ('/bench/pressure/supply', None, 'p_supply'),
    ('/bench/pressure/port_a', None, 'p_port_a'),
    ('/bench/pressure/port_b', None, 'p_port_b'),
    ('/bench/pressure/pilot_a', None, 'p_pilot_a'),
    ('/bench/pressure/pilot_b', None, 'p_pilot_b'),
    ('/bench/cylinder/joint_state', 'position', 'position'),
    ('/bench/cylinder/joint_state', 'velocity', 'velocity'),
    ('/bench/valve/spool', None, 'spool'),
    ('/bench/flow/a', None, 'q_a'),
    ('/bench/valve/command', None, 'command'),
)
"""Bag series compared with the offline run: (topic, field, Recording column)."""


def write_scenario(directory: Path, template: str, duration: float, name: str) -> Path:
    """A scenario file from ``template`` with the repository's bench and ``duration`` s."""
    path = directory / f'{name}.yaml'
    path.write_text(template.format(bench=BENCH, duration=duration))
    return path


def start_graph(scenario: Scenario, out: Path, mode: str, logs: Path, **kwargs: Any) -> Graph:
    """A started graph writing node logs under ``logs``."""
    graph = Graph(scenario, out, mode, log_dir=logs, overwrite=True, **kwargs)
    graph.start()
    return graph


def run_graph(scenario: Scenario, out: Path, mode: str, logs: Path, timeout: float = 120.0,
              **kwargs: Any) -> GraphResult:
    """Run the graph to the scenario's end; the node logs are shown if it fails."""
    graph = start_graph(scenario, out, mode, logs, **kwargs)
    try:
        return graph.wait(timeout)
    except Exception as exc:
        raise AssertionError(f'{exc}\n{dump_logs(logs)}') from exc
    finally:
        graph.close()


def dump_logs(logs: Path) -> str:
    """The tails of every node log, for a failure message."""
    parts = []
    for log in sorted(logs.glob('*.log')):
        tail = log.read_text(errors='replace').splitlines()[-15:]
        parts.append(f'--- {log.name}\n' + '\n'.join(tail))
    return '\n'.join(parts)


def wait_for_log(log: Path, text: str, timeout: float = 60.0) -> None:
    """Wait until ``text`` appears in a node's log file."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if log.exists() and text in log.read_text(errors='replace'):
            return
        time.sleep(0.05)
    raise AssertionError(f'{text!r} not in {log} within {timeout} s')


def offline(path: Path) -> Recording:
    """The offline run of a scenario file."""
    return run(load_scenario(path), progress=False)


def series(bag: Path, topic: str, field: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Log times (ns, int64, exact) and values of one series of a bag."""
    from rosbags.highlevel import AnyReader

    _, values = read_series(bag, topic, field)
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        times = [t for _, t, _ in reader.messages(connections=conns)]
    return np.asarray(times, dtype=np.int64), values


def raw_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a bag as (topic, log time ns, CDR bytes), in log-time order."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a - b| / max(|b|, tiny)."""
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def diagnostics(bag: Path) -> list[dict[str, str]]:
    """The plant's /diagnostics values of a bag, in order."""
    found = []
    for _, _, _, msg in read_bag(bag, ['/diagnostics']):
        for status in msg.status:
            if status.name == 'hydrobench: plant':
                values = {kv.key: kv.value for kv in status.values}
                values['level'] = str(int.from_bytes(bytes(status.level), 'little')
                                      if isinstance(status.level, bytes | bytearray)
                                      else int(status.level))
                values['message'] = status.message
                found.append(values)
    return found


def record_diagnostics() -> dict[str, dict[str, Any]]:
    """Graph overrides that also record /diagnostics."""
    from hydrobench.nodes.recorder import default_topics

    return {'recorder': {'topics': [*default_topics('cylinder'), '/diagnostics']}}


def fifo_permitted() -> bool:
    """Whether this machine lets a process take SCHED_FIFO (root, CAP_SYS_NICE, rtprio)."""
    import subprocess
    import sys

    probe = subprocess.run([sys.executable, '-c', 'import os; os.sched_setscheduler('
                            '0, os.SCHED_FIFO, os.sched_param(1))'], capture_output=True)
    return probe.returncode == 0


def assert_equals_offline(bag: Path, scenario_file: Path) -> None:
    """Every SERIES of the bag has the offline run's stamps exactly and its values to 1e-9."""
    recording = offline(scenario_file)
    t_ref = np.round(recording['time'] * 1e9).astype(np.int64)
    for topic, field, column in SERIES:
        t, v = series(bag, topic, field)
        assert len(t) == len(t_ref), f'{topic}: {len(t)} samples, offline {len(t_ref)}'
        np.testing.assert_array_equal(t, t_ref, err_msg=topic)
        assert relative_error(v, recording[column]) <= 1e-9, topic


def stop_foreign(foreign: subprocess.Popen[bytes]) -> None:
    """SIGTERM, then SIGKILL after 10 s: the foreign controller has no bound on its rclpy
    teardown (hydrobench's nodes have, nodes/exit_bound.py), which now and then never
    returns; the graph's result is what the tests judge."""
    foreign.terminate()
    try:
        foreign.wait(10)
    except subprocess.TimeoutExpired:
        foreign.kill()
        foreign.wait()
