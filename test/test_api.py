"""The Python API (``import hydrobench as hb``): the same functions as the CLI, checked
against the bag decoded by rosbags, the file's values, and the docs' example."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hydrobench as hb

REPO = Path(__file__).resolve().parents[1]
STEP = REPO / 'config' / 'scenarios' / 'open_loop_step.yaml'


@pytest.fixture(scope='module')
def step_run() -> hb.Run:
    return hb.simulate(STEP)


def _decoded(bag: Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(log times s, message values) of a Float64/FluidPressure topic, read by rosbags."""
    from rosbags.highlevel import AnyReader

    times, values = [], []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            times.append(t_ns / 1e9)
            values.append(getattr(msg, 'fluid_pressure', getattr(msg, 'data', None)))
    return np.array(times), np.array(values)


def test_run_arrays_are_what_the_cli_bag_holds(step_run: hb.Run, tmp_path: Path) -> None:
    bag = tmp_path / 'cli'
    subprocess.run([sys.executable, '-m', 'hydrobench', 'simulate', str(STEP), '-o', str(bag),
                    '--quiet'], check=True, cwd=REPO)
    t, p_a = _decoded(bag, '/bench/pressure/a')
    np.testing.assert_array_equal(t, step_run.time)
    np.testing.assert_array_equal(p_a, step_run['p_a'])
    _, command = _decoded(bag, '/bench/valve/command')
    np.testing.assert_array_equal(command, step_run['command'])
    assert command.min() == -2.0 and command[0] == 0.0 and command[-1] == 0.0


def test_write_bag_equals_streaming_it(step_run: hb.Run, tmp_path: Path) -> None:
    streamed = hb.simulate(STEP, bag=tmp_path / 'a' / 'run').bag
    written = step_run.write_bag(tmp_path / 'b' / 'run')
    for name in ('run.mcap', 'metadata.yaml'):
        assert (streamed / name).read_bytes() == (written / name).read_bytes()


def test_write_bag_refuses_to_replace_a_non_bag(step_run: hb.Run, tmp_path: Path) -> None:
    target = tmp_path / 'notes'
    target.mkdir()
    (target / 'keep.txt').write_text('mine')
    with pytest.raises(hb.HydrobenchError, match='is not a bag'):
        step_run.write_bag(target, overwrite=True)
    assert (target / 'keep.txt').read_text() == 'mine'


def test_overrides_take_datasheet_units() -> None:
    heavy = hb.load_scenario(STEP, overrides={'cylinder.mass': '50 kg', 'valve.tau': '5 ms',
                                              'supply': {'pressure': '80 bar'}})
    bench = heavy.bench
    assert bench['cylinder']['mass'] == 50.0
    assert bench['valve']['tau'] == pytest.approx(0.005)
    assert bench['supply']['pressure'] == pytest.approx(80e5)  # gauge Pa, as in the files


def test_bad_override_names_the_key_and_unit() -> None:
    with pytest.raises(hb.ConfigError) as err:
        hb.load_scenario(STEP, overrides={'cylinder.mass': '50 bar'})
    text = str(err.value)
    assert 'overrides' in text and 'cylinder.mass' in text and 'bar' in text


def test_a_heavier_mass_changes_the_motion(step_run: hb.Run) -> None:
    heavy = hb.simulate(STEP, overrides={'cylinder.mass': '500 kg'})
    assert heavy.scenario.bench['cylinder']['mass'] == 500.0
    assert not np.array_equal(heavy['position'], step_run['position'])
    assert np.array_equal(heavy.time, step_run.time)


def test_dataframe_holds_the_signals(step_run: hb.Run) -> None:
    frame = step_run.to_dataframe()
    assert frame.index.name == 'time'
    np.testing.assert_array_equal(frame.index.to_numpy(), step_run.time)
    np.testing.assert_array_equal(frame['p_b'].to_numpy(), step_run['p_b'])
    assert {'command', 'spool', 'p_a', 'p_b', 'position', 'velocity', 'q_a'} <= set(frame)


def test_compare_of_a_run_with_its_own_bag_is_exact(step_run: hb.Run, tmp_path: Path) -> None:
    bag = step_run.write_bag(tmp_path / 'own')
    result = hb.compare(bag, step_run, ['p_a', 'p_b', 'position'])
    for m in result.metrics.values():
        assert m.rmse == pytest.approx(0.0, abs=1e-9)


def test_compare_finds_the_difference_of_two_runs(step_run: hb.Run) -> None:
    slow = hb.simulate(STEP, overrides={'valve.tau': '50 ms'})
    result = hb.compare(step_run, slow, ['position'])
    diff = np.max(np.abs(slow['position'] - step_run['position']))
    assert result.metrics['position'].max_error == pytest.approx(diff, rel=1e-6)
    assert result.metrics['position'].nrmse > 0.0


def test_import_hydrobench_loads_no_heavy_module() -> None:
    code = ('import sys, hydrobench as hb; '
            'print(sorted(m for m in ("numpy", "scipy", "rclpy", "matplotlib", "yaml") '
            'if m in sys.modules)); hb.simulate; print("numpy" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.split('\n')
    assert out[0] == '[]'
    assert out[1] == 'True'


def test_unknown_api_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match='no attribute'):
        hb.no_such_thing  # noqa: B018


def test_docs_example_runs(tmp_path: Path) -> None:
    text = (REPO / 'docs' / 'api.md').read_text()
    block = re.search(r'```python\n(.*?)```', text, flags=re.S).group(1)
    scratch = tmp_path / 'work'
    scratch.mkdir()
    (scratch / 'config').symlink_to(REPO / 'config')
    env = {**os.environ, 'PYTHONPATH': str(REPO)}
    done = subprocess.run([sys.executable, '-c', block], cwd=scratch, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == '50.0'
    assert '0.0' in lines
    assert any(line.startswith('position: NRMSE') for line in lines)
    assert (scratch / 'bags' / 'heavy' / 'metadata.yaml').is_file()
