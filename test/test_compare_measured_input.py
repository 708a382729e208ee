"""Driving the model from a measurement: the measured command (and supply pressure) as the
stimulus reproduces the run it was measured from, and compares as identical."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis.compare import compare
from hydrobench.config.scenario import load_scenario
from hydrobench.control.stimuli import Sampled, Steps
from hydrobench.io.bag import BagWriter
from hydrobench.io.measurements import read_measurement
from hydrobench.io.samples import write_sample
from hydrobench.simulation.measured_input import (
    InputError,
    apply_input,
    grid_hold,
    prepare_input,
    run_with_input,
    simulate_with_input,
)
from hydrobench.simulation.offline import run

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / 'config' / 'scenarios'
FIELDS = ('p_a', 'p_b', 'position', 'velocity', 'spool', 'q_a')


@pytest.fixture()
def hydrobench(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN201
    """``hydrobench.cli.main.main`` with the data subcommands registered."""
    from hydrobench.cli import main as cli

    return cli.main


@pytest.fixture(scope='module')
def step():  # noqa: ANN201
    """The open-loop step scenario, shortened: step at 0.5 s, back at 1.2 s, 2 s long."""
    scenario = load_scenario(SCENARIOS / 'open_loop_step.yaml')
    return dataclasses.replace(scenario, duration=2.0,
                               stimulus=Steps(0.0, [(0.5, -2.0), (1.2, 0.0)]))


@pytest.fixture(scope='module')
def step_bag(step, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('meas') / 'measured'
    with BagWriter(out) as writer:
        run(step, sink=lambda t, s, sp: write_sample(writer, t, s, 'cylinder', sp),
            progress=False)
    return out


def test_grid_hold_is_a_zero_order_hold_on_the_ticks() -> None:
    times = np.array([10.0, 10.0015, 10.004])
    grid, held = grid_hold(times, np.array([1.0, 2.0, 3.0]), 10.0, 1000.0, 5)
    np.testing.assert_array_equal(grid, [0.0, 0.001, 0.002, 0.003, 0.004, 0.005])
    np.testing.assert_array_equal(held, [1.0, 1.0, 2.0, 2.0, 3.0, 3.0])


def test_measured_command_reproduces_the_run(step, step_bag: Path) -> None:
    original = run(step, progress=False)
    driven = apply_input(step, step_bag)
    assert isinstance(driven.stimulus, Sampled)
    assert driven.duration == step.duration
    replay = run(driven, progress=False)
    for name in ('command', *FIELDS):
        np.testing.assert_array_equal(replay[name], original[name], err_msg=name)


def test_measured_supply_pressure_is_imposed(step, step_bag: Path) -> None:
    measured = read_measurement(step_bag)
    data = measured.series()
    held = simulate_with_input(step, data, supply=True)
    original = run(step, progress=False)
    for name in FIELDS:
        np.testing.assert_allclose(held[name], original[name], rtol=1e-9,
                                   atol=1e-9 * np.ptp(original[name]), err_msg=name)
    t, p = data['p_supply']
    dropped = np.where(t >= 1.0, p - 30e5, p)
    lower = simulate_with_input(step, {**data, 'p_supply': (t, dropped)}, supply=True)
    np.testing.assert_array_equal(lower['p_supply'], np.interp(lower['time'], t, dropped))
    late = lower['time'] > 1.3
    assert (lower['p_a'][late] < original['p_a'][late] - 1e5).all()


def test_measurement_with_its_own_clock_and_a_closed_loop_scenario(step, tmp_path: Path
                                                                   ) -> None:
    t = 1_714_557_600.0 + np.arange(1501) * 1e-3
    u = np.where(np.arange(1501) >= 300, 1.5, 0.0)
    servo = load_scenario(SCENARIOS / 'position_servo.yaml')
    rec = simulate_with_input(servo, {'command': (t, u)})
    assert len(rec['time']) == 1501 and rec['time'][-1] == pytest.approx(1.5)
    np.testing.assert_array_equal(rec['command'], u)
    assert np.isnan(rec['setpoint']).all()
    with pytest.raises(InputError, match='no valve command'):
        simulate_with_input(step, {'p_a': (t, u)})
    with pytest.raises(InputError, match='less than one tick'):
        simulate_with_input(step, {'command': (t[:1].repeat(2), u[:2])})
    with pytest.raises(InputError, match='no supply pressure'):
        simulate_with_input(step, {'command': (t, u)}, supply=True)
    friction = load_scenario(SCENARIOS / 'seal_friction.yaml')
    with pytest.raises(InputError, match='friction_test'):
        simulate_with_input(friction, {'command': (t, u)})


def test_prepare_input_is_a_drop_in_for_cmd_simulate(step, step_bag: Path, tmp_path: Path,
                                                     hydrobench,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    """What cmd_simulate does with --input: the driven scenario, a runner, a bag; compare."""
    for supply in (False, True):
        scenario, runner = prepare_input(step, step_bag, supply=supply)
        out = tmp_path / f'sim_{supply}'
        with BagWriter(out, custom_data={'hydrobench.scenario': scenario.name}) as writer:
            def sink(t_ns: int, sample: object, setpoint: float | None,
                     writer: BagWriter = writer, actuator: str = scenario.actuator) -> None:
                write_sample(writer, t_ns, sample, actuator, setpoint)

            recording = runner(scenario, sink=sink, method=None, progress=False)
        assert len(recording['time']) == 2001
        code = hydrobench(['compare', str(step_bag), str(out), '--json', '--max-nrmse',
                           '1e-6'])
        doc = json.loads(capsys.readouterr().out)
        assert code == 0, doc
        assert doc['alignment'] == {'method': 'event', 'offset': 0.0, 'signal': 'command',
                                    'reference_event': pytest.approx(0.4991),
                                    'candidate_event': pytest.approx(0.4991)}


def test_a_csv_measurement_drives_the_model(step, step_bag: Path, tmp_path: Path) -> None:
    measured = read_measurement(step_bag)
    csv = tmp_path / 'plc.csv'
    t = measured.signals['command'].times
    u_amp = 5.0 - measured.signals['command'].values / 2.0   # 5 V neutral, 0 V full
    csv.write_text('t_ms,U_amp\n' + ''.join(f'{a * 1e3!r},{b!r}\n'
                                             for a, b in zip(t.tolist(), u_amp.tolist(),
                                                             strict=True)))
    mapping = tmp_path / 'plc.yaml'
    mapping.write_text('time: {column: t_ms, unit: ms}\nsignals:\n  command:\n'
                       '    column: U_amp\n    unit: V\n'
                       '    scale: {from: [5 V, 0 V], to: [0 V, 10 V]}\n')
    rec = run_with_input(step, csv, mapping)
    result = compare(measured.series(), {k: (rec['time'], rec[k]) for k in FIELDS})
    assert max(m.nrmse for m in result.metrics.values()) < 1e-9
