"""Ziegler-Nichols tuning: ultimate gain, reaction curve, relay feedback; the test loops.

Everything here works on a generic closed loop, a callable ``loop(controller, duration)
-> Response`` that runs a setpoint step with any object having ``update(setpoint,
measurement) -> command`` (the :class:`~hydrobench.control.pid.PID`, or the :class:`Relay`),
and on a generic open-loop step ``step(amplitude, duration) -> Response``. The third-order
lag with a known answer (:func:`lag_loop`) and the bench servos (:func:`bench_loop`) provide
both, so the same code is checked on the first and used on the second.

Rules (Ziegler & Nichols 1942; Astrom & Hagglund, *PID Controllers*, 1995, tables 4.1-4.2):

=====  ======================  ==============  =============
rule   ultimate gain (Ku, Tu)  reaction (a, L)
=====  ======================  ==============  =============
P      Kp = 0.5 Ku             Kp = 1/a
PI     Kp = 0.45 Ku, Ti = Tu/1.2   Kp = 0.9/a, Ti = 3 L
PID    Kp = 0.6 Ku, Ti = Tu/2, Td = Tu/8   Kp = 1.2/a, Ti = 2 L, Td = L/2
=====  ======================  ==============  =============

with a = K L / T (= R L, R the steepest slope per unit step) and, in the parallel form of
the PID, Ki = Kp/Ti, Kd = Kp Td and the derivative filter Tf = Td/N (N = 10).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq
from scipy.signal import find_peaks

from hydrobench.analysis import AnalysisError
from hydrobench.control.pid import PID, PIDGains

RULES = ("P", "PI", "PID")
METHODS = ("ultimate", "step", "relay")


class Controller(Protocol):
    """What a closed loop drives: one command per sample from setpoint and measurement."""

    def update(self, setpoint: float, measurement: float) -> float:
        """The command for this sample."""
        ...


@dataclass(frozen=True)
class Response:
    """Sampled series of one experiment (SI): time s, setpoint, output, command."""

    time: np.ndarray
    setpoint: np.ndarray
    output: np.ndarray
    command: np.ndarray
    step_time: float = 0.0


ClosedLoop = Callable[[Controller, float], Response]
OpenLoopStep = Callable[[float, float], Response]
Progress = Callable[[str], None]


class Relay:
    """Relay with hysteresis for the Astrom-Hagglund experiment: bias +- amplitude.

    The output switches to bias + d when the error exceeds +hysteresis and to bias - d when
    it falls below -hysteresis (it starts at bias + d).
    """

    def __init__(self, amplitude: float, bias: float = 0.0, hysteresis: float = 0.0) -> None:
        if not amplitude > 0.0 or hysteresis < 0.0:
            raise AnalysisError("relay amplitude must be > 0 and hysteresis >= 0")
        self.amplitude = float(amplitude)
        self.bias = float(bias)
        self.hysteresis = float(hysteresis)
        self.high = True

    def update(self, setpoint: float, measurement: float) -> float:
        """Relay output for the error setpoint - measurement."""
        error = setpoint - measurement
        if error > self.hysteresis:
            self.high = True
        elif error < -self.hysteresis:
            self.high = False
        return self.bias + (self.amplitude if self.high else -self.amplitude)


# --- rules ------------------------------------------------------------------------------


def _check_rule(rule: str) -> str:
    name = rule.upper()
    if name not in RULES:
        raise AnalysisError(f"rule must be one of {', '.join(RULES)}, got {rule!r}")
    return name


def zn_ultimate(ku: float, tu: float, rule: str) -> tuple[float, float, float]:
    """(Kp, Ti, Td) of the Ziegler-Nichols frequency-response rule (Ti = inf: no I)."""
    rule = _check_rule(rule)
    if not (ku > 0.0 and tu > 0.0):
        raise AnalysisError(f"need Ku > 0 and Tu > 0, got Ku = {ku:g}, Tu = {tu:g}")
    if rule == "P":
        return 0.5 * ku, math.inf, 0.0
    if rule == "PI":
        return 0.45 * ku, tu / 1.2, 0.0
    return 0.6 * ku, 0.5 * tu, 0.125 * tu


def zn_reaction(a: float, dead_time: float, rule: str) -> tuple[float, float, float]:
    """(Kp, Ti, Td) of the Ziegler-Nichols step-response rule from a = K L/T and L."""
    rule = _check_rule(rule)
    if not (a > 0.0 and dead_time > 0.0):
        raise AnalysisError(f"need a > 0 and L > 0, got a = {a:g}, L = {dead_time:g}")
    if rule == "P":
        return 1.0 / a, math.inf, 0.0
    if rule == "PI":
        return 0.9 / a, 3.0 * dead_time, 0.0
    return 1.2 / a, 2.0 * dead_time, 0.5 * dead_time


def parallel_gains(kp: float, ti: float, td: float, base: PIDGains | None = None,
                   filter_ratio: float = 10.0) -> PIDGains:
    """PIDGains of the parallel form from Kp, Ti, Td (Ki = Kp/Ti, Kd = Kp Td, Tf = Td/N).

    Options other than the gains (limits, anti-windup, weights) are those of ``base``.
    """
    if not filter_ratio > 0.0:
        raise AnalysisError(f"the derivative filter ratio N must be > 0, got {filter_ratio:g}")
    base = base or PIDGains()
    ki = kp / ti if math.isfinite(ti) and ti > 0.0 else 0.0
    return replace(base, kp=kp, ki=ki, kd=kp * td, tracking_time=0.0,
                   derivative_filter=td / filter_ratio if td > 0.0 else 0.0)


# --- oscillation analysis ---------------------------------------------------------------


@dataclass(frozen=True)
class Oscillation:
    """Extrema of an oscillating output and what they say about it."""

    times: np.ndarray
    """times of the alternating extrema used, s"""
    swings: np.ndarray
    """|y(extremum i) - y(extremum i-1)|, from the second extremum on"""
    growth: float
    """log of the amplitude ratio per period (0 sustained, < 0 decaying, > 0 growing)"""
    period: float
    """mean period, s (twice the mean spacing of the extrema)"""
    amplitude: float
    """half the mean swing of the analysed extrema (output units)"""
    early_growth: float = math.nan
    """growth over the first half of the extrema after the transient"""
    floor: float = 0.0
    """swing the decay tends to: 0 for a geometric decay, > 0 towards a limit cycle"""

    @property
    def exponential(self) -> bool:
        """Growth or decay at one rate throughout, as a linear loop has (early and late
        growth agree within 25 %)."""
        return (math.isfinite(self.early_growth) and self.growth * self.early_growth > 0.0
                and abs(self.growth - self.early_growth) <= 0.25 * abs(self.early_growth))


def _extrema(t: np.ndarray, y: np.ndarray, prominence: float) -> tuple[np.ndarray, np.ndarray]:
    """Alternating maxima and minima (times parabolically refined, values)."""
    hi, _ = find_peaks(y, prominence=prominence)
    lo, _ = find_peaks(-y, prominence=prominence)
    idx = np.concatenate([hi, lo])
    kind = np.concatenate([np.ones(len(hi)), -np.ones(len(lo))])
    order = np.argsort(idx)
    idx, kind = idx[order], kind[order]
    keep: list[int] = []
    for j in range(len(idx)):
        if keep and kind[keep[-1]] == kind[j]:
            if kind[j] * y[idx[j]] > kind[keep[-1]] * y[idx[keep[-1]]]:
                keep[-1] = j
            continue
        keep.append(j)
    idx = idx[keep]
    times = t[idx].astype(float)
    values = y[idx].astype(float)
    inner = (idx > 0) & (idx < len(y) - 1)
    for n in np.nonzero(inner)[0]:
        i = idx[n]
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2.0 * y1 + y2
        if den != 0.0:
            shift = 0.5 * (y0 - y2) / den
            if abs(shift) <= 1.0:
                times[n] = t[i] + shift * (t[i + 1] - t[i])
                values[n] = y1 - 0.25 * (y0 - y2) * shift
    return times, values


def analyse_oscillation(t: np.ndarray, y: np.ndarray, t_from: float = 0.0, *,
                        skip: int = 2, tail: float = 0.5) -> Oscillation | None:
    """Growth, period and amplitude of the oscillation of ``y`` after ``t_from``.

    Extrema need a prominence of 1e-3 of the output's range after ``t_from`` (numerical
    ripple and stick-slip noise are ignored); the first ``skip`` are the step's transient.
    The growth is the slope of log(swing) against time over the last ``tail`` of the
    extrema, times the period. None when there are fewer than 4 usable extrema.
    """
    keep = t >= t_from
    tt, yy = np.asarray(t)[keep], np.asarray(y)[keep]
    if len(tt) < 5:
        return None
    spread = float(np.max(yy) - np.min(yy))
    if spread <= 0.0:
        return None
    times, values = _extrema(tt, yy, 1e-3 * spread)
    times, values = times[skip:], values[skip:]
    if len(times) < 4:
        return None
    swings = np.abs(np.diff(values))
    mid = 0.5 * (times[1:] + times[:-1])
    first = min(int(len(swings) * (1.0 - tail)), len(swings) - 3)
    first = max(first, 0)
    s_mid, s_sw = mid[first:], swings[first:]
    period = 2.0 * float(np.mean(np.diff(times[first:])))
    if np.any(s_sw <= 0.0):
        return None
    slope = float(np.polyfit(s_mid, np.log(s_sw), 1)[0])
    early_growth = math.nan
    if first >= 3 and np.all(swings[:first] > 0.0):
        early_growth = float(np.polyfit(mid[:first], np.log(swings[:first]), 1)[0]) * period
    return Oscillation(times=times, swings=swings, growth=slope * period, period=period,
                       amplitude=0.5 * float(np.mean(s_sw)), early_growth=early_growth,
                       floor=_decay_floor(s_sw))


def _decay_floor(swings: np.ndarray) -> float:
    """Where a monotonically decaying sequence of swings tends, extrapolating its differences
    geometrically (exactly 0 for a geometric decay); the last swing when not decaying."""
    d = np.diff(swings)
    if not np.all(d < 0.0):
        return float(swings[-1])
    if len(d) < 3:
        return 0.0
    ratio = math.exp(float(np.polyfit(np.arange(len(d)), np.log(-d), 1)[0]))
    if ratio >= 1.0:
        return 0.0
    return max(0.0, float(swings[-1] + d[-1] * ratio / (1.0 - ratio)))


# --- ultimate gain ----------------------------------------------------------------------


@dataclass(frozen=True)
class Trial:
    """One closed-loop run of the ultimate-gain search."""

    kp: float
    growth: float
    """log amplitude ratio per period (-inf: no oscillation)"""
    period: float
    amplitude: float
    floor_ratio: float = 0.0
    """floor of the decay over the last swing (see Oscillation.floor)"""
    exponential: bool = False

    @property
    def sustained(self) -> bool:
        """Not decaying to zero: decay under ULTIMATE_GROWTH_TOL per period, or a decay
        that levels off at a limit cycle (floor above half the last swing)."""
        return self.growth > -ULTIMATE_GROWTH_TOL or self.floor_ratio > 0.5


ULTIMATE_GROWTH_TOL = 0.005
"""A trial oscillates 'sustainedly' when its amplitude decays by less than 0.5 % per period."""


@dataclass(frozen=True)
class UltimateGain:
    """Result of the ultimate-gain search."""

    ku: float
    tu: float
    amplitude: float
    trials: list[Trial]
    response: Response
    detection: str
    extra: dict[str, Any] = field(default_factory=dict)


def _trial(loop: ClosedLoop, kp: float, duration: float, base: PIDGains,
           period: float, bias: float) -> tuple[Trial, Response]:
    gains = replace(base, kp=kp, ki=0.0, kd=0.0, feedforward=0.0)
    pid = PID(gains, period)
    pid.reset(integral=bias)
    response = loop(pid, duration)
    osc = analyse_oscillation(response.time, response.output, response.step_time)
    if osc is None:
        return Trial(kp, -math.inf, math.nan, 0.0), response
    ratio = osc.floor / osc.swings[-1] if osc.swings[-1] > 0.0 else 0.0
    return Trial(kp, osc.growth, osc.period, osc.amplitude, ratio, osc.exponential), response


def ultimate_gain(loop: ClosedLoop, period: float, duration: float, kp_start: float, *,
                  base: PIDGains | None = None, bias: float = 0.0, rel_tol: float = 0.01,
                  max_runs: int = 60, progress: Progress | None = None) -> UltimateGain:
    """Raise the P gain until sustained oscillation: Ku and Tu of ``loop``.

    Each trial runs a P controller (period ``period`` s, output ``bias`` at zero error) for
    ``duration`` s and measures the
    growth per period of the output's swings (:func:`analyse_oscillation`). The gain is
    doubled (or halved) from ``kp_start`` until one trial decays and the next sustains
    (decay under 0.5 % per period, or a decay levelling off at a limit cycle), then bisected
    geometrically to ``rel_tol``. One more run a little above tells the two kinds of loop
    apart: if it grows exponentially (a linear-like loop), Ku is the root of the growth by
    Brent's method; if it levels off (a limit cycle, as friction and the valve's nonlinearity
    make on the bench), Ku is the smallest sustaining gain. Tu is the period measured at Ku.
    """
    if not kp_start > 0.0:
        raise AnalysisError("the start gain must be > 0 (give the scenario a controller.kp)")
    if not duration > 0.0:
        raise AnalysisError("the experiment duration must be > 0 s")
    base = base or PIDGains()
    trials: list[Trial] = []
    responses: dict[float, Response] = {}

    def run(kp: float) -> Trial:
        trial, response = _trial(loop, kp, duration, base, period, bias)
        trials.append(trial)
        responses[kp] = response
        if progress:
            state = "sustained" if trial.sustained else "decaying"
            progress(f"kp = {kp:.6g}: growth {trial.growth:+.4f}/period ({state})")
        if len(trials) > max_runs:
            raise AnalysisError(f"no sustained oscillation found in {max_runs} runs "
                                f"(last kp = {kp:g}); the loop may be unconditionally stable")
        return trial

    t = run(kp_start)
    if t.sustained:
        hi = t
        lo = run(kp_start / 2.0)
        while lo.sustained:
            hi, lo = lo, run(lo.kp / 2.0)
    else:
        lo = t
        hi = run(kp_start * 2.0)
        while not hi.sustained:
            lo, hi = hi, run(hi.kp * 2.0)
    while hi.kp / lo.kp - 1.0 > rel_tol:
        mid = run(math.sqrt(lo.kp * hi.kp))
        if mid.sustained:
            hi = mid
        else:
            lo = mid
    detection = (f"P-only runs of {duration:g} s after a setpoint step; peaks and troughs of "
                 "the output after the first two; growth = slope of log(swing) x period "
                 "over the last half of them; sustained when the decay is under "
                 f"{100 * ULTIMATE_GROWTH_TOL:g} %/period or levels off towards a limit "
                 "cycle; Ku bracketed to "
                 f"{100 * rel_tol:g} %")
    ku, at = hi.kp, hi
    above = run(hi.kp * (1.0 + 5.0 * rel_tol))
    if (above.growth > ULTIMATE_GROWTH_TOL and above.exponential and lo.exponential
            and math.isfinite(lo.growth)):
        def growth(kp: float) -> float:
            return run(kp).growth

        ku = brentq(growth, lo.kp, above.kp, xtol=1e-6 * lo.kp, rtol=1e-6, maxiter=20)
        at = min(trials, key=lambda trial: abs(trial.kp - ku))
        detection += ("; the growth rises exponentially through 0 (a linear-like loop): Ku is "
                      "its root (Brent)")
    else:
        detection += ("; above it the oscillation levels off (a limit cycle): Ku is the "
                      "smallest sustaining gain")
    detection += f"; {len(trials)} runs"
    tu = at.period if math.isfinite(at.period) else hi.period
    return UltimateGain(ku=ku, tu=tu, amplitude=at.amplitude, trials=trials,
                        response=responses[at.kp], detection=detection)


# --- relay feedback ---------------------------------------------------------------------


@dataclass(frozen=True)
class RelayResult:
    """Result of the relay experiment (describing-function estimate of Ku and Tu)."""

    ku: float
    tu: float
    amplitude: float
    """limit-cycle amplitude of the output, half its peak-to-peak (output units)"""
    relay_amplitude: float
    hysteresis: float
    cycles: int
    response: Response
    detection: str


def relay_feedback(loop: ClosedLoop, duration: float, amplitude: float, *, bias: float = 0.0,
                   hysteresis: float = 0.0, cycles: int = 4) -> RelayResult:
    """Astrom-Hagglund relay experiment: Ku = 4 d/(pi sqrt(a^2 - eps^2)), Tu = cycle period.

    ``amplitude`` d and ``bias`` are in command units; the limit cycle is measured over its
    last ``cycles`` periods (peak-to-peak of the output, period from the relay's switching).
    """
    relay = Relay(amplitude, bias, hysteresis)
    response = loop(relay, duration)
    t, y, u = response.time, response.output, response.command
    after = t >= response.step_time
    high = u[after] > bias
    up_times = t[after][1:][~high[:-1] & high[1:]]
    if len(up_times) < cycles + 2:
        raise AnalysisError(f"the relay made {len(up_times)} cycles in {duration:g} s; "
                            f"run longer or raise the relay amplitude (need {cycles + 2})")
    window = (t >= up_times[-cycles - 1]) & (t < up_times[-1])
    tu = float(np.mean(np.diff(up_times[-cycles - 1:])))
    a = 0.5 * float(np.max(y[window]) - np.min(y[window]))
    if a <= hysteresis:
        raise AnalysisError("the relay's limit cycle is not larger than its hysteresis")
    ku = 4.0 * amplitude / (math.pi * math.sqrt(a * a - hysteresis * hysteresis))
    detection = (f"relay d = {amplitude:g} around {bias:g}, hysteresis {hysteresis:g}; "
                 f"Tu = mean of the last {cycles} periods between upward switchings, a = half "
                 "the output's peak-to-peak over them; Ku = 4d/(pi sqrt(a^2 - eps^2))")
    return RelayResult(ku=ku, tu=tu, amplitude=a, relay_amplitude=amplitude,
                       hysteresis=hysteresis, cycles=cycles, response=response,
                       detection=detection)


# --- reaction curve ---------------------------------------------------------------------


@dataclass(frozen=True)
class ReactionCurve:
    """Tangent construction on an open-loop step response (per unit of step)."""

    slope: float
    """R: steepest output slope per unit of command step, 1/s (output units per command)"""
    dead_time: float
    """L: where the steepest tangent crosses the initial value, s after the step"""
    gain: float
    """K: static gain per unit of command step (nan for an integrating process)"""
    time_constant: float
    """T = K/R, s (nan for an integrating process)"""
    integrating: bool
    response: Response

    @property
    def a(self) -> float:
        """a = R L = K L/T, the ZN step-response parameter."""
        return self.slope * self.dead_time


def reaction_curve(response: Response, step: float, *, final_window: float = 0.1) -> ReactionCurve:
    """The reaction curve of a command step of size ``step`` applied at response.step_time.

    The steepest slope comes from the central difference of the output; the process counts
    as integrating when its slope over the last ``final_window`` is still above 30 % of it.
    """
    if step == 0.0:
        raise AnalysisError("the command step must not be 0")
    t, y = response.time, response.output
    after = t >= response.step_time
    ta, ya = t[after], y[after]
    if len(ta) < 10:
        raise AnalysisError("the step response has fewer than 10 samples after the step")
    y0 = float(y[np.nonzero(t <= response.step_time)[0][-1]]) if np.any(
        t <= response.step_time) else float(ya[0])
    slope = np.gradient(ya, ta) * math.copysign(1.0, step)
    i = int(np.argmax(slope))
    s_max = float(slope[i])
    if not s_max > 0.0:
        raise AnalysisError("the output does not move in the direction of the step")
    tail = ta >= ta[-1] - final_window * (ta[-1] - ta[0])
    end_slope = float(np.mean(slope[tail]))
    integrating = end_slope > 0.3 * s_max
    rise = (ya[i] - y0) * math.copysign(1.0, step)
    dead = float(ta[i] - rise / s_max - response.step_time)
    if dead <= 0.0:
        raise AnalysisError("the steepest tangent crosses the initial value before the step: "
                            "no dead time to tune with (sample the response finer?)")
    r = s_max / abs(step)
    if integrating:
        return ReactionCurve(r, dead, math.nan, math.nan, True, response)
    gain = (float(np.mean(ya[tail])) - y0) / step
    return ReactionCurve(r, dead, gain, abs(gain) / r, False, response)


# --- the known plant: n equal first-order lags ------------------------------------------


def _lag_matrices(order: int, time_constant: float, gain: float,
                  period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of gain/(T s + 1)^order."""
    a = np.zeros((order, order))
    b = np.zeros(order)
    for i in range(order):
        a[i, i] = -1.0 / time_constant
        if i:
            a[i, i - 1] = 1.0 / time_constant
    b[0] = gain / time_constant
    big = np.zeros((order + 1, order + 1))
    big[:order, :order] = a * period
    big[:order, order] = b * period
    e = expm(big)
    c = np.zeros(order)
    c[-1] = 1.0
    return e[:order, :order], e[:order, order], c


def lag_loop(order: int = 3, time_constant: float = 1.0, gain: float = 1.0,
             period: float = 1e-3, setpoint: float = 1.0, step_time: float = 0.0) -> ClosedLoop:
    """Closed loop around gain/(T s + 1)^order sampled at ``period`` (ZOH): a step of the
    setpoint from 0 to ``setpoint`` at ``step_time``."""
    ad, bd, c = _lag_matrices(order, time_constant, gain, period)

    def loop(controller: Controller, duration: float) -> Response:
        n = int(round(duration / period)) + 1
        x = np.zeros(order)
        t = np.arange(n) * period
        r = np.where(t >= step_time, setpoint, 0.0)
        y = np.empty(n)
        u = np.empty(n)
        for k in range(n):
            y[k] = c @ x
            u[k] = controller.update(r[k], y[k])
            x = ad @ x + bd * u[k]
        return Response(t, r, y, u, step_time)

    return loop


def lag_step(order: int = 3, time_constant: float = 1.0, gain: float = 1.0,
             period: float = 1e-3, step_time: float = 0.0) -> OpenLoopStep:
    """Open-loop step of gain/(T s + 1)^order (exact at the samples)."""
    ad, bd, c = _lag_matrices(order, time_constant, gain, period)

    def step(amplitude: float, duration: float) -> Response:
        n = int(round(duration / period)) + 1
        t = np.arange(n) * period
        u = np.where(t >= step_time, amplitude, 0.0)
        x = np.zeros(order)
        y = np.empty(n)
        for k in range(n):
            y[k] = c @ x
            x = ad @ x + bd * u[k]
        return Response(t, np.full(n, np.nan), y, u, step_time)

    return step


# --- the bench servos -------------------------------------------------------------------


def _require_servo(scenario: Any) -> None:
    if not scenario.closed_loop:
        raise AnalysisError(f"scenario {scenario.name} is not a servo (circuit "
                            f"{scenario.circuit}); use position_servo, motor_velocity_servo or "
                            "motor_position_servo")


def _output_index(scenario: Any) -> int:
    from hydrobench.model import layout as L

    return L.V if scenario.circuit == "motor_velocity_servo" else L.X


def servo_step(scenario: Any) -> tuple[float, float]:
    """(initial setpoint, size of its first step) of a servo scenario, SI."""
    from hydrobench.control.stimuli import event_times

    _require_servo(scenario)
    r0 = scenario.stimulus.value(0.0)
    events = [t for t in event_times(scenario.stimulus, scenario.duration) if t > 0.0]
    end = scenario.stimulus.value(events[0]) if events else scenario.stimulus.value(
        scenario.duration)
    if end == r0:
        raise AnalysisError(f"scenario {scenario.name}'s setpoint does not change")
    return r0, end - r0


def operating_command(scenario: Any, target: float) -> float:
    """The valve command holding a velocity servo's motor at ``target`` rad/s (the bench's
    rest state under that command, by Brent's method on the command); 0 for position."""
    from scipy.optimize import brentq as root

    from hydrobench.model import layout as L
    from hydrobench.simulation.plant import Plant

    if scenario.circuit != "motor_velocity_servo" or target == 0.0:
        return 0.0

    def speed(u: float) -> float:
        return float(Plant(scenario.bench, initial_command=u).state[L.V]) - target

    lo, hi = (0.0, 10.0) if target > 0.0 else (-10.0, 0.0)
    if speed(lo) * speed(hi) > 0.0:
        raise AnalysisError(f"no valve command reaches {target:g} rad/s at rest")
    return float(root(speed, lo, hi, xtol=1e-9))


def bench_loop(scenario: Any, *, start: float | None = None, step: float | None = None,
               step_time: float = 0.02, bias: float = 0.0) -> ClosedLoop:
    """Closed loop of a servo scenario's bench for tuning experiments.

    The bench starts at rest under the valve command ``bias`` (see
    :func:`operating_command`: the motor turning at the setpoint of a velocity servo); the
    setpoint is ``start`` (default: the scenario's initial setpoint), stepping by ``step``
    (default: the scenario's first step) at ``step_time``. The loop samples the controlled
    variable each period 1/rate and holds the command, as :func:`hydrobench.simulation.offline.run`
    does; a controller is expected to output ``bias`` at zero error (e.g. a PID whose
    integral starts at bias).
    """
    from hydrobench.simulation.plant import Plant

    r_init, first = servo_step(scenario)
    r0 = r_init if start is None else float(start)
    size = first if step is None else float(step)
    index = _output_index(scenario)
    rate = scenario.rate

    def loop(controller: Controller, duration: float) -> Response:
        plant = Plant(scenario.bench, initial_command=bias)
        n = int(round(duration * rate)) + 1
        t = np.arange(n) / rate
        r = np.where(t >= step_time, r0 + size, r0)
        y = np.empty(n)
        u = np.empty(n)
        for k in range(n):
            y[k] = plant.state[index]
            u[k] = controller.update(r[k], y[k])
            plant.advance((k + 1) / rate, u[k])
        return Response(t, r, y, u, step_time)

    return loop


def bench_open_step(scenario: Any, *, bias: float = 0.0, step_time: float = 0.02,
                    output_rate: float | None = None) -> OpenLoopStep:
    """Open-loop valve-command step of a servo scenario's bench (compiled schedule).

    The bench starts at rest under ``bias`` V; the command steps to bias + amplitude at
    ``step_time``; the controlled variable is recorded at ``output_rate`` (default: rate).
    """
    from hydrobench.simulation.plant import Plant

    _require_servo(scenario)
    index = _output_index(scenario)
    rate = output_rate or scenario.rate

    def step(amplitude: float, duration: float) -> Response:
        plant = Plant(scenario.bench, initial_command=bias)
        n = int(round(duration * rate)) + 1
        t = np.arange(n) / rate
        times = np.union1d(t, [step_time])
        commands = np.where(times >= step_time, bias + amplitude, bias)
        record = np.isin(times, t)
        cols = plant.run_schedule(times, commands, record)
        y = cols["velocity"] if index != 0 else cols["position"]
        return Response(cols["time"], np.full(len(y), np.nan), y, cols["command"], step_time)

    return step
