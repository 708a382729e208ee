"""Stimuli (steps, ramp, sine, chirp, square, table, sampled), their parsing, the signal node.

Every expected value is written out from the documented definition in this file, never taken
from the code under test.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from test_graph_support import (
    BENCH,
    assert_equals_offline,
    offline,
    run_graph,
    series,
)

from hydrobench.config.errors import ConfigError
from hydrobench.config.scenario import load_scenario
from hydrobench.control.stimuli import Chirp, Ramp, Sampled, Sine, Square, Steps, Table, event_times

TWO_PI = 2.0 * math.pi


# --- steps -----------------------------------------------------------------------------------

def test_steps_hold_initial_then_each_value_from_its_time_on() -> None:
    stim = Steps(initial=0.5, steps=[(2.0, -2.0), (0.5, 3.0), (1.25, 1.0)])  # given unsorted
    cases = [(-1.0, 0.5), (0.0, 0.5), (0.4999, 0.5), (0.5, 3.0), (1.0, 3.0), (1.2499, 3.0),
             (1.25, 1.0), (1.9999, 1.0), (2.0, -2.0), (100.0, -2.0)]
    for t, want in cases:
        assert stim.value(t) == want, t
    assert stim.events() == (0.5, 1.25, 2.0)


def test_steps_without_steps_is_constant() -> None:
    stim = Steps(initial=-1.5)
    assert [stim.value(t) for t in (-1.0, 0.0, 7.0)] == [-1.5, -1.5, -1.5]
    assert stim.events() == ()
    assert event_times(stim, 10.0) == []


# --- ramp ------------------------------------------------------------------------------------

def test_ramp_is_linear_between_start_and_end_and_held_outside() -> None:
    v0, v1, t0, t1 = -1.0, 3.0, 0.2, 1.2
    stim = Ramp(v0, v1, t0, t1)
    for t in (-1.0, 0.0, 0.2):
        assert stim.value(t) == v0
    for t in (1.2, 1.5, 50.0):
        assert stim.value(t) == v1
    for t in (0.2000001, 0.45, 0.7, 1.0, 1.1999999):
        assert stim.value(t) == pytest.approx(v0 + (v1 - v0) * (t - t0) / (t1 - t0),
                                              rel=1e-14, abs=1e-14)
    assert stim.value(0.7) == pytest.approx(1.0, abs=1e-14)  # the midpoint
    assert stim.events() == ()


# --- sine ------------------------------------------------------------------------------------

@pytest.mark.parametrize('t', [-0.5, 0.0, 0.1, 0.2999, 0.3, 0.3001, 0.425, 0.55, 0.8, 1.0,
                               2.7, 10.0])
def test_sine_follows_its_definition(t: float) -> None:
    amplitude, f, offset, start = 2.0, 0.8, -0.25, 0.3
    stim = Sine(amplitude, f, offset, start)
    want = offset if t < start else offset + amplitude * math.sin(TWO_PI * f * (t - start))
    assert stim.value(t) == pytest.approx(want, abs=1e-13)


def test_sine_special_points_and_continuity() -> None:
    amplitude, f, offset, start = 1.5, 2.0, 0.5, 0.1
    stim = Sine(amplitude, f, offset, start)
    quarter = 1.0 / (4.0 * f)
    assert stim.value(start) == pytest.approx(offset, abs=1e-15)
    assert stim.value(start + quarter) == pytest.approx(offset + amplitude, abs=1e-13)
    assert stim.value(start + 2 * quarter) == pytest.approx(offset, abs=1e-13)
    assert stim.value(start + 3 * quarter) == pytest.approx(offset - amplitude, abs=1e-13)
    # starts from its offset with sin(0) = 0: no jump at the start, so no events
    assert abs(stim.value(start - 1e-9) - stim.value(start + 1e-9)) < 1e-7
    assert stim.events() == ()
    assert event_times(stim, 5.0) == []


# --- chirp -----------------------------------------------------------------------------------

def _chirp_cycles(f0: float, f1: float, duration: float, tau: float) -> float:
    """Phase / (2 pi) of the documented linear chirp, tau s after its start."""
    return f0 * tau + (f1 - f0) * tau * tau / (2.0 * duration)


@pytest.mark.parametrize('t', [-1.0, 0.0, 0.2499, 0.25, 0.4, 0.77, 1.0, 1.5, 1.7499, 1.75])
def test_chirp_follows_its_definition(t: float) -> None:
    amplitude, f0, f1, duration, offset, start = 1.2, 2.0, 10.0, 1.5, 0.3, 0.25
    stim = Chirp(amplitude, f0, f1, duration, offset, start)
    tau = t - start
    if tau < 0.0:
        want = offset
    else:
        want = offset + amplitude * math.sin(TWO_PI * _chirp_cycles(f0, f1, duration, tau))
    assert stim.value(t) == pytest.approx(want, abs=1e-12)


def test_chirp_is_its_offset_after_the_sweep() -> None:
    stim = Chirp(1.2, 2.0, 10.0, 1.5, 0.3, 0.25)
    for t in (1.7501, 2.0, 100.0):
        assert stim.value(t) == 0.3


def _zero_crossings(value, offset: float, a: float, b: float, step: float) -> list[float]:
    """Sign changes of value(t) - offset on [a, b], refined by bisection."""
    grid = np.arange(a, b, step)
    v = np.array([value(t) - offset for t in grid])
    found = []
    for i in np.nonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)[0]:
        lo, hi = float(grid[i]), float(grid[i + 1])
        s_lo = math.copysign(1.0, v[i])
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if math.copysign(1.0, value(mid) - offset) == s_lo:
                lo = mid
            else:
                hi = mid
        found.append(0.5 * (lo + hi))
    return found


@pytest.mark.parametrize(('f0', 'f1'), [(2.0, 10.0), (12.0, 3.0)])
def test_chirp_instantaneous_frequency_is_the_linear_sweep(f0: float, f1: float) -> None:
    amplitude, duration, offset, start = 1.2, 1.5, 0.3, 0.25
    stim = Chirp(amplitude, f0, f1, duration, offset, start)
    rate = (f1 - f0) / duration  # Hz/s
    # zero crossings where the cycle count is n/2: tau_n solves f0 tau + rate tau^2 / 2 = n / 2
    total = _chirp_cycles(f0, f1, duration, duration)
    analytic = []
    for n in range(1, int(math.floor(2.0 * total)) + 1):
        tau = (-f0 + math.sqrt(f0 * f0 + rate * n)) / rate
        if tau < duration - 1e-6:
            analytic.append(start + tau)
    found = _zero_crossings(stim.value, offset, start + 1e-6, start + duration - 1e-6, 1e-4)
    assert len(found) == len(analytic) > 10
    np.testing.assert_allclose(found, analytic, rtol=0, atol=1e-9)
    # at a zero crossing |dv/dt| = amplitude * 2 pi f(t): the frequency by central differences
    h = 1e-6
    for t in found:
        slope = (stim.value(t + h) - stim.value(t - h)) / (2.0 * h)
        f_inst = f0 + (f1 - f0) * (t - start) / duration
        assert abs(slope) / (TWO_PI * amplitude) == pytest.approx(f_inst, rel=1e-6), t
    # and the crossing spacing: half a period of the frequency at the mid-time
    for a, b in zip(found, found[1:], strict=False):
        mid = 0.5 * (a + b)
        f_mid = f0 + (f1 - f0) * (mid - start) / duration
        assert 1.0 / (2.0 * (b - a)) == pytest.approx(f_mid, rel=1e-9)
    assert stim.events() == (start + duration,)  # the drop back to the offset


def test_chirp_end_jump_is_an_event() -> None:
    amplitude, f0, f1, duration, offset, start = 1.0, 1.0, 5.0, 0.7, 0.0, 0.0
    stim = Chirp(amplitude, f0, f1, duration, offset, start)
    end_value = offset + amplitude * math.sin(TWO_PI * _chirp_cycles(f0, f1, duration, duration))
    assert abs(end_value - offset) > 0.5  # sin(2 pi 2.1) = sin(0.2 pi): a real jump
    jump = abs(stim.value(start + duration + 1e-9) - stim.value(start + duration - 1e-9))
    assert jump > 0.5
    assert start + duration in event_times(stim, 2.0)


# --- square ----------------------------------------------------------------------------------

def test_square_levels_inside_each_half_period_and_outside() -> None:
    amplitude, f, offset, start, stop = 2.0, 4.0, 1.0, 0.05, 1.0
    stim = Square(amplitude, f, offset, start, stop)
    period = 1.0 / f
    for t in (-1.0, 0.0, 0.0499, 1.0, 1.0001, 20.0):
        assert stim.value(t) == offset, t
    for j in range(3):  # periods wholly before stop
        for frac in (0.001, 0.25, 0.499):
            assert stim.value(start + (j + frac) * period) == offset + amplitude
        for frac in (0.501, 0.75, 0.999):
            assert stim.value(start + (j + frac) * period) == offset - amplitude


def test_square_duty_cycle_is_one_half() -> None:
    amplitude, f, offset, start = 0.5, 3.0, 0.0, 0.1
    stim = Square(amplitude, f, offset, start)
    periods, per_period = 5, 6000
    dt = 1.0 / (f * per_period)
    t = start + (np.arange(periods * per_period) + 0.5) * dt  # midpoints, never on an edge
    v = np.array([stim.value(x) for x in t])
    assert set(np.unique(v)) == {offset + amplitude, offset - amplitude}
    assert np.count_nonzero(v > offset) == periods * per_period // 2
    # high first: each period's first half is high, its second half low
    phase = np.arange(periods * per_period) % per_period
    np.testing.assert_array_equal(v > offset, phase < per_period // 2)


def test_square_events_are_its_edges_and_its_stop() -> None:
    f, start, stop = 4.0, 0.05, 1.0
    stim = Square(2.0, f, 1.0, start, stop)
    half = 0.5 / f
    # edges at start + i/(2f) before stop (0.05 .. 0.925), then the stop
    want = [start + i * half for i in range(8)] + [stop]
    np.testing.assert_allclose(stim.events(2.0), want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(event_times(stim, 2.0), want, rtol=0, atol=1e-15)
    np.testing.assert_allclose(event_times(stim, 0.5), want[:4], rtol=0, atol=1e-15)
    # no stop: edges up to the duration; a start at 0 is no event within (0, duration]
    free = Square(1.0, 2.0)
    np.testing.assert_allclose(event_times(free, 1.0), [0.25, 0.5, 0.75, 1.0], rtol=0,
                               atol=1e-15)


def test_square_value_jumps_at_each_event() -> None:
    stim = Square(2.0, 4.0, 1.0, 0.05, 1.0)
    eps = 1e-9
    for i, e in enumerate(stim.events(2.0)):
        before, after = stim.value(e - eps), stim.value(e + eps)
        if i == 0:
            assert (before, after) == (1.0, 3.0)
        elif e == 1.0:
            assert (before, after) == (-1.0, 1.0)
        else:
            assert {before, after} == {3.0, -1.0} and before != after


def _square_exact(amplitude: float, f: str, offset: float, start: str, t: Fraction) -> float:
    """The documented square wave in exact arithmetic (edges where the phase is k/2)."""
    if t < Fraction(start):
        return offset
    phase = ((t - Fraction(start)) * Fraction(f)) % 1
    return offset + (amplitude if phase < Fraction(1, 2) else -amplitude)


def test_square_level_on_its_edges_is_the_new_level() -> None:
    amplitude, offset = 1.0, 0.0
    stim = Square(amplitude, 2.5, offset, 0.2)
    wrong = []
    for k in range(200, 5001, 200):  # 1 kHz ticks on the edges 0.2 + i / 5 s
        t = Fraction(k, 1000)
        want = _square_exact(amplitude, '2.5', offset, '0.2', t)
        got = stim.value(k * 1_000_000 / 1e9)  # the tick time as the nodes compute it
        if got != want:
            wrong.append(k)
    fast = Square(amplitude, 7.0, offset)
    for i, e in enumerate(fast.events(1.0)):
        want = offset + (amplitude if i % 2 == 0 else -amplitude)
        if fast.value(e) != want:
            wrong.append(e)
    assert wrong == []


# --- table -----------------------------------------------------------------------------------

def _piecewise_linear(points: list[tuple[float, float]], t: float) -> float:
    """The documented table: linear between points, held beyond the ends, a time given twice
    being a jump to the later value."""
    if t < points[0][0]:
        return points[0][1]
    if t >= points[-1][0]:
        return points[-1][1]
    for (ta, va), (tb, vb) in zip(points, points[1:], strict=False):
        if ta <= t < tb:
            return va + (vb - va) * (t - ta) / (tb - ta)
    raise AssertionError(t)


TABLE = [(0.2, 1.0), (0.5, 3.0), (1.0, -1.0), (1.0, 4.0), (2.0, 4.0), (2.5, 0.0)]


@pytest.mark.parametrize('t', [-1.0, 0.0, 0.2, 0.35, 0.5, 0.6, 0.9999, 1.0, 1.5, 2.0, 2.1,
                               2.25, 2.5, 3.0, 99.0])
def test_table_interpolates_linearly_and_holds_outside(t: float) -> None:
    stim = Table([p[0] for p in TABLE], [p[1] for p in TABLE])
    assert stim.value(t) == pytest.approx(_piecewise_linear(TABLE, t), abs=1e-12)


def test_table_values_written_out() -> None:
    stim = Table([p[0] for p in TABLE], [p[1] for p in TABLE])
    assert stim.value(0.0) == 1.0  # held before the first point
    assert stim.value(0.35) == pytest.approx(2.0)  # midway 1 -> 3
    assert stim.value(0.75) == pytest.approx(1.0)  # midway 3 -> -1
    assert stim.value(1.0 - 1e-9) == pytest.approx(-1.0, abs=1e-7)
    assert stim.value(1.0) == 4.0  # the jump has happened at its time
    assert stim.value(2.25) == pytest.approx(2.0)
    assert stim.value(7.0) == 0.0  # held after the last point


def test_table_events_are_its_jumps_only() -> None:
    stim = Table([p[0] for p in TABLE], [p[1] for p in TABLE])
    assert stim.events() == (1.0,)  # the corners at 0.5, 2.0 and 2.5 are continuous
    assert event_times(stim, 3.0) == [1.0]
    assert event_times(stim, 0.9) == []
    single = Table([0.3], [2.0])
    assert [single.value(t) for t in (0.0, 0.3, 5.0)] == [2.0, 2.0, 2.0]
    assert single.events() == ()


@pytest.mark.parametrize(('times', 'values'), [
    ([0.0, 1.0, 0.5], [0.0, 1.0, 2.0]),  # decreasing times
    ([0.0, 1.0], [0.0]),  # lengths differ
    ([], []),  # empty
])
def test_table_rejects_bad_points(times: list[float], values: list[float]) -> None:
    with pytest.raises(ValueError):
        Table(times, values)


# --- sampled and event_times -----------------------------------------------------------------

def test_sampled_is_a_zero_order_hold_with_events_at_changes() -> None:
    times = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    values = np.array([1.0, 1.0, 2.5, 2.5, -1.0])
    stim = Sampled(times, values)
    cases = [(-0.5, 1.0), (0.0, 1.0), (0.15, 1.0), (0.2, 2.5), (0.3999, 2.5), (0.4, -1.0),
             (9.0, -1.0)]
    for t, want in cases:
        assert stim.value(t) == want, t
    assert stim.events() == (0.2, 0.4)
    assert event_times(stim, 0.3) == [0.2]


def test_event_times_are_sorted_unique_and_within_the_run() -> None:
    stim = Steps(0.0, [(3.0, 1.0), (0.0, 2.0), (1.0, 3.0), (5.0, 4.0)])
    assert event_times(stim, 4.0) == [1.0, 3.0]  # 0 (the start) and 5 (after the end) dropped
    assert event_times(stim, 5.0) == [1.0, 3.0, 5.0]  # the end itself is in
    square = Square(1.0, 1.0, 0.0, 0.5, 1.0)  # its stop is also its second edge
    np.testing.assert_allclose(event_times(square, 2.0), [0.5, 1.0], rtol=0, atol=1e-15)
    for stim in (Ramp(0.0, 1.0, 0.0, 1.0), Sine(1.0, 1.0)):
        assert event_times(stim, 2.0) == []
    assert event_times(Chirp(1.0, 1.0, 2.0, 0.5, 0.0, 0.25), 2.0) == [0.75]  # its end


# --- scenario parsing ------------------------------------------------------------------------

def _scenario(tmp_path: Path, circuit: str, stimulus: str, extra: str = '') -> Path:
    path = tmp_path / 'scenario.yaml'
    path.write_text(f'bench: {BENCH}\ncircuit: {circuit}\nduration: 1 s\n'
                    f'stimulus: {stimulus}\n{extra}')
    return path


SERVO = 'controller: {kp: 200}\n'
MOTOR = 'bench_overrides: {actuator: motor}\ncontroller: {kp: 0.02}\n'
RPM = 2.0 * math.pi / 60.0

PARSED = [
    ('open_loop', '{kind: steps, initial: 500 mV, steps: [[1.5 s, -2 V], [200 ms, 1]]}', '',
     Steps, {'initial': 0.5, 'steps': [(0.2, 1.0), (1.5, -2.0)]}),
    ('open_loop', '{kind: ramp, start_value: -1 V, end_value: 3, start: 100 ms, end: 2.6 s}',
     '', Ramp, {'start_value': -1.0, 'end_value': 3.0, 'start': 0.1, 'end': 2.6}),
    ('open_loop', '{kind: ramp, start_value: -1 V, end_value: 3, start: 100 ms, end: 0.6 s}',
     '', Ramp, {'start_value': -1.0, 'end_value': 3.0, 'start': 0.1, 'end': 0.6}),
    ('open_loop', '{kind: sine, amplitude: 2 V, frequency: 0.5 Hz, offset: -250 mV, '
     'start: 0.2 s}', '', Sine,
     {'amplitude': 2.0, 'frequency': 0.5, 'offset': -0.25, 'start': 0.2}),
    ('open_loop', '{kind: sine, amplitude: 1, frequency: 2 kHz}', '', Sine,
     {'amplitude': 1.0, 'frequency': 2000.0, 'offset': 0.0, 'start': 0.0}),
    ('open_loop', '{kind: chirp, amplitude: 1.5 V, f0: 0.5 Hz, f1: 20 Hz, duration: 4 s, '
     'offset: 0.1 V, start: 500 ms}', '', Chirp,
     {'amplitude': 1.5, 'f0': 0.5, 'f1': 20.0, 'duration': 4.0, 'offset': 0.1,
      'start': 0.5}),
    ('open_loop', '{kind: square, amplitude: 1 V, frequency: 2 Hz, start: 0.25 s, '
     'stop: 1750 ms}', '', Square,
     {'amplitude': 1.0, 'frequency': 2.0, 'offset': 0.0, 'start': 0.25, 'stop': 1.75}),
    ('open_loop', '{kind: square, amplitude: 3, frequency: 10 Hz}', '', Square,
     {'amplitude': 3.0, 'frequency': 10.0, 'offset': 0.0, 'start': 0.0, 'stop': math.inf}),
    ('position_servo', '{kind: table, points: [[0 s, 150 mm], [0.5 s, 0.16 m], [1 s, 15 cm], '
     '[1.2 s, 155]]}', SERVO, Table,
     {'times': [0.0, 0.5, 1.0, 1.2], 'values': [0.15, 0.16, 0.15, 0.155]}),
    ('position_servo', '{kind: sine, amplitude: 10 mm, frequency: 0.5 Hz, offset: 150}', SERVO,
     Sine, {'amplitude': 0.01, 'frequency': 0.5, 'offset': 0.15, 'start': 0.0}),
    ('motor_velocity_servo', '{kind: ramp, start_value: 0, end_value: 1500 rpm, end: 1 s}',
     MOTOR, Ramp, {'start_value': 0.0, 'end_value': 1500 * RPM, 'start': 0.0, 'end': 1.0}),
    ('motor_position_servo', '{kind: square, amplitude: 30 deg, frequency: 1 Hz, offset: 1}',
     MOTOR, Square, {'amplitude': math.pi / 6, 'frequency': 1.0, 'offset': 1.0, 'start': 0.0,
                     'stop': math.inf}),
]


@pytest.mark.parametrize(('circuit', 'stimulus', 'extra', 'cls', 'fields'), PARSED,
                         ids=[f'parsed-{i}' for i in range(len(PARSED))])
def test_scenario_stimulus_loads_in_si(tmp_path: Path, circuit: str, stimulus: str, extra: str,
                                       cls: type, fields: dict[str, object]) -> None:
    scenario = load_scenario(_scenario(tmp_path, circuit, stimulus, extra))
    stim = scenario.stimulus
    assert type(stim) is cls
    for name, want in fields.items():
        np.testing.assert_allclose(np.asarray(getattr(stim, name), dtype=float),
                                   np.asarray(want, dtype=float), rtol=1e-15, atol=0,
                                   err_msg=name)


BAD = [
    ('open_loop', '{kind: triangle, amplitude: 1 V}', 'stimulus.kind', 'triangle'),
    ('open_loop', '{kind: sine, amplitude: 1 V, frequency: -2 Hz}', 'stimulus.frequency',
     'above 0 Hz'),
    ('open_loop', '{kind: chirp, amplitude: 1 V, f0: 1 Hz, f1: 0 Hz, duration: 1 s}',
     'stimulus.f1', 'above 0 Hz'),
    ('open_loop', '{kind: sine, amplitude: 1 V, frequency: 1 Hz, phase: 0.5}', 'stimulus.phase',
     'unknown key'),
    ('open_loop', '{kind: sine, amplitude: 2 mm, frequency: 1 Hz}', 'stimulus.amplitude',
     'voltage'),
    ('open_loop', '{kind: square, amplitude: 1 V}', 'stimulus.frequency', 'missing'),
    ('open_loop', '{kind: sine, amplitude: 1 V, frequency: 3 V}', 'stimulus.frequency',
     'frequency'),
    ('open_loop', '{kind: ramp, start_value: 0, end_value: 1, start: 1 s, end: 0.5 s}',
     'stimulus.end', 'after start'),
    ('open_loop', '{kind: steps, steps: [[-1 s, 2 V]]}', 'stimulus.steps[0]', '>= 0 s'),
    ('position_servo', '{kind: table, points: [[0 s, 150 mm], [0.5 s, 160 mm], '
     '[0.3 s, 150 mm]]}', 'stimulus.points', 'must not decrease'),
    ('position_servo', '{kind: table, points: [[0 s, 150 mm], [0.5 s]]}', 'stimulus.points[1]',
     'pair'),
    ('position_servo', '{kind: table, points: []}', 'stimulus.points', 'at least one'),
]


@pytest.mark.parametrize(('circuit', 'stimulus', 'key', 'text'), BAD,
                         ids=[f'bad-{i}' for i in range(len(BAD))])
def test_bad_stimulus_names_file_and_key(tmp_path: Path, circuit: str, stimulus: str, key: str,
                                         text: str) -> None:
    path = _scenario(tmp_path, circuit, stimulus, SERVO if circuit == 'position_servo' else '')
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    error = info.value
    assert error.file == str(path)
    assert error.key == key
    message = str(error)
    assert message.startswith(f'{path}: {key}: ') and text in message.splitlines()[0]
    assert 'Traceback' not in message


def test_chirp_duration_must_be_positive(tmp_path: Path) -> None:
    path = _scenario(tmp_path, 'open_loop',
                     '{kind: chirp, amplitude: 1 V, f0: 1 Hz, f1: 5 Hz, duration: -2 s}')
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert info.value.key == 'stimulus.duration'


# --- the signal node in the graph ------------------------------------------------------------

SINE_OPEN_LOOP = """\
description: open loop, a 2.5 Hz sine of the valve voltage from 0.1 s on
bench: {bench}
circuit: open_loop
duration: 1 s
rate: 1 kHz
stimulus: {{kind: sine, amplitude: 1.5 V, frequency: 2.5 Hz, offset: 0.25 V, start: 100 ms}}
"""

TABLE_SERVO_POINTS = [(0.0, 150.0), (0.1, 150.0), (0.3, 170.0), (0.3, 160.0), (0.45, 165.0)]

TABLE_SERVO = """\
description: position servo following a piecewise-linear setpoint, one jump at 0.3 s
bench: {bench}
circuit: position_servo
duration: 0.5 s
stimulus: {{kind: table, points: [{points}]}}
controller: {{kp: 200}}
"""


@pytest.mark.ros
def test_sine_command_lockstep_is_the_analytic_sine(ros_env: dict[str, str],
                                                     tmp_path: Path) -> None:
    path = tmp_path / 'sine_open_loop.yaml'
    path.write_text(SINE_OPEN_LOOP.format(bench=BENCH))
    bag = tmp_path / 'bag'
    result = run_graph(load_scenario(path), bag, 'lockstep', tmp_path / 'logs')
    assert result.returncodes == {'recorder': 0, 'signal': 0, 'plant': 0}
    t_ns, command = series(bag, '/bench/valve/command')
    # 1 s at 1 kHz: ticks k = 0 .. 1000, one command each, logged at k ms
    ticks = np.arange(1001, dtype=np.int64)
    np.testing.assert_array_equal(t_ns, ticks * 1_000_000)
    t = ticks / 1000.0
    amplitude, f, offset, start = 1.5, 2.5, 0.25, 0.1
    want = np.where(t < start, offset, offset + amplitude * np.sin(2 * np.pi * f * (t - start)))
    assert np.max(np.abs(command - want)) <= 1e-12
    assert command[0] == offset and command[200] == pytest.approx(offset + amplitude, abs=1e-12)
    assert_equals_offline(bag, path)


@pytest.mark.ros
def test_table_setpoint_lockstep_is_the_interpolated_table(ros_env: dict[str, str],
                                                           tmp_path: Path) -> None:
    points = ', '.join(f'[{t} s, {v} mm]' for t, v in TABLE_SERVO_POINTS)
    path = tmp_path / 'table_servo.yaml'
    path.write_text(TABLE_SERVO.format(bench=BENCH, points=points))
    bag = tmp_path / 'bag'
    result = run_graph(load_scenario(path), bag, 'lockstep', tmp_path / 'logs')
    assert set(result.returncodes.values()) == {0} and 'controller' in result.returncodes
    # a run shorter than the signal's look-ahead: all its values go out at once, and the
    # signal stays on the plant's feed until the plant ticks (else tick 0 waits 60 s)
    assert 'not connected' not in (tmp_path / 'logs' / 'plant.log').read_text()
    t_ns, setpoint = series(bag, '/bench/setpoint')
    ticks = np.arange(501, dtype=np.int64)
    np.testing.assert_array_equal(t_ns, ticks * 1_000_000)
    si = [(t, v * 1e-3) for t, v in TABLE_SERVO_POINTS]
    want = np.array([_piecewise_linear(si, k / 1000.0) for k in ticks])
    assert np.max(np.abs(setpoint - want)) <= 1e-12
    assert setpoint[200] == pytest.approx(0.160, abs=1e-12)  # midway 150 -> 170 mm
    assert setpoint[299] == pytest.approx(0.1699, abs=1e-12)
    assert setpoint[300] == pytest.approx(0.160, abs=1e-12)  # after the jump at 0.3 s
    assert setpoint[500] == pytest.approx(0.165, abs=1e-12)  # held after the last point
    assert_equals_offline(bag, path)
    np.testing.assert_array_equal(setpoint, offline(path)['setpoint'])
