"""Step-response metrics of a servo: rise time, overshoot, settling, errors, valve effort.

Conventions (those of MATLAB's ``stepinfo``, so numbers compare with the course's tools),
for a step of the setpoint at t0 from the output's value y0 to the output's final value
y_f (mean of the last ``final_window`` of the step's window):

* rise time: from 10 % to 90 % of y_f - y0 (linear interpolation between samples);
* overshoot: (peak beyond y_f)/(y_f - y0), in %; 0 if the output never passes y_f;
* settling time: from t0 until the output stays within +-2 % of |y_f - y0| around y_f;
* steady-state error: target - y_f (setpoint after the step less the final output);
* IAE, ISE, ITAE: integrals of |e|, e^2 and (t - t0)|e| with e = r - y over the window
  (trapezoidal rule);
* peak command: largest |u| in the window (V).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass

import numpy as np

from hydrobench.analysis import AnalysisError

METRIC_NAMES = ("rise_time", "overshoot", "settling_time", "steady_state_error", "iae", "ise",
                "itae", "peak_command")
"""Names of the step metrics, as used by ``--metric signal:name`` and in the JSON output."""

UNITS = {"rise_time": "s", "overshoot": "%", "settling_time": "s", "iae": "unit*s",
         "ise": "unit^2*s", "itae": "unit*s^2", "steady_state_error": "unit",
         "peak_command": "V"}


@dataclass(frozen=True)
class StepMetrics:
    """Metrics of one step response (SI; overshoot in %)."""

    start: float
    end: float
    initial: float
    target: float
    final: float
    rise_time: float
    overshoot: float
    settling_time: float
    steady_state_error: float
    iae: float
    ise: float
    itae: float
    peak_command: float

    def as_dict(self) -> dict[str, float | None]:
        """JSON-ready dict (NaN becomes None)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v)
                for k, v in asdict(self).items()}


def _crossing(t: np.ndarray, z: np.ndarray, level: float) -> float:
    """First time z reaches ``level`` (z rising from below), interpolated; NaN if never."""
    above = np.nonzero(z >= level)[0]
    if len(above) == 0:
        return math.nan
    i = above[0]
    if i == 0:
        return float(t[0])
    z0, z1 = z[i - 1], z[i]
    return float(t[i - 1] + (level - z0) / (z1 - z0) * (t[i] - t[i - 1]))


def step_metrics(t: np.ndarray, y: np.ndarray, r: np.ndarray | None = None,
                 u: np.ndarray | None = None, *, start: float | None = None,
                 target: float | None = None, band: float = 0.02,
                 final_window: float = 0.05) -> StepMetrics:
    """Metrics of the response ``y(t)`` to one setpoint step (see the module docstring).

    ``r`` is the setpoint series (or give ``target``); ``start`` the step time (default: the
    first sample); ``u`` the valve command for the peak command. Times in s.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or len(t) < 3:
        raise AnalysisError("step metrics need time and output series of equal length >= 3")
    if not np.all(np.isfinite(y)) or not np.all(np.diff(t) > 0.0):
        raise AnalysisError("step metrics need finite outputs at increasing times")
    t0 = float(t[0]) if start is None else float(start)
    keep = t >= t0 - 1e-12
    if np.count_nonzero(keep) < 3:
        raise AnalysisError(f"fewer than 3 samples after the step at {t0:g} s")
    tw, yw = t[keep], y[keep]
    if r is not None:
        rw = np.asarray(r, dtype=float)[keep]
        goal = float(rw[-1]) if target is None else float(target)
    elif target is not None:
        goal = float(target)
        rw = np.full_like(yw, goal)
    else:
        raise AnalysisError("step metrics need the setpoint series or the target value")
    before = np.nonzero(t <= t0 + 1e-12)[0]
    y0 = float(y[before[-1]]) if len(before) else float(yw[0])
    span = tw[-1] - tw[0]
    tail = tw >= tw[-1] - final_window * span
    y_final = float(np.mean(yw[tail]))
    change = y_final - y0
    rise = overshoot = settling = math.nan
    if abs(change) > 1e-12 * max(1.0, abs(y0), abs(y_final)):
        z = (yw - y0) / change
        rise = _crossing(tw, z, 0.9) - _crossing(tw, z, 0.1)
        overshoot = max(0.0, float(np.max(z)) - 1.0) * 100.0
        outside = np.nonzero(np.abs(z - 1.0) > band)[0]
        if len(outside) == 0:
            settling = 0.0
        elif outside[-1] == len(z) - 1:
            settling = math.nan
        else:
            i = outside[-1]
            d0, d1 = abs(z[i] - 1.0), abs(z[i + 1] - 1.0)
            frac = (d0 - band) / (d0 - d1) if d0 != d1 else 1.0
            settling = float(tw[i] + frac * (tw[i + 1] - tw[i]) - t0)
    e = rw - yw
    peak = math.nan
    if u is not None:
        peak = float(np.max(np.abs(np.asarray(u, dtype=float)[keep])))
    return StepMetrics(
        start=t0, end=float(tw[-1]), initial=y0, target=goal, final=y_final,
        rise_time=rise, overshoot=overshoot, settling_time=settling,
        steady_state_error=goal - y_final,
        iae=float(np.trapezoid(np.abs(e), tw)), ise=float(np.trapezoid(e * e, tw)),
        itae=float(np.trapezoid((tw - t0) * np.abs(e), tw)), peak_command=peak)


def find_steps(t: np.ndarray, r: np.ndarray, *, relative: float = 1e-3) -> list[int]:
    """Indices where the setpoint jumps by more than ``relative`` of its range (not ramps)."""
    r = np.asarray(r, dtype=float)
    finite = np.isfinite(r)
    if not np.any(finite):
        return []
    spread = float(np.nanmax(r) - np.nanmin(r))
    if spread == 0.0:
        return []
    jumps = np.abs(np.diff(np.where(finite, r, np.nan))) > relative * spread
    return [int(i) + 1 for i in np.nonzero(jumps)[0]]


def all_step_metrics(t: np.ndarray, y: np.ndarray, r: np.ndarray,
                     u: np.ndarray | None = None) -> list[StepMetrics]:
    """Metrics of every setpoint step, each over the window up to the next step."""
    t = np.asarray(t, dtype=float)
    steps = find_steps(t, r)
    if not steps:
        raise AnalysisError("the setpoint has no step: nothing to measure")
    bounds = [*steps, len(t)]
    results = []
    for i0, i1 in zip(bounds[:-1], bounds[1:], strict=True):
        if i1 - i0 < 3:
            continue
        s = slice(i0 - 1, i1)
        results.append(step_metrics(t[s], np.asarray(y)[s], np.asarray(r)[s],
                                    None if u is None else np.asarray(u)[s], start=t[i0]))
    if not results:
        raise AnalysisError("the setpoint's steps are too close together to measure")
    return results


@dataclass(frozen=True)
class ServoRun:
    """The series of one servo run (SI): time, setpoint, controlled output, valve command."""

    time: np.ndarray
    setpoint: np.ndarray
    output: np.ndarray
    command: np.ndarray
    signal: str
    actuator: str


def read_servo_bag(path: str | os.PathLike[str], signal: str = "auto") -> ServoRun:
    """The setpoint, controlled output and valve command of a servo run's bag.

    ``signal``: 'position', 'velocity' or 'auto' (the joint-state field that follows the
    setpoint best). All series are put on the setpoint's time stamps.
    """
    from hydrobench.io import BagError, read_series_many, topics

    if signal not in ("auto", "position", "velocity"):
        raise AnalysisError(f"signal must be auto, position or velocity, got {signal!r}")
    last: BagError | None = None
    for actuator, joint in (("cylinder", topics.CYLINDER_JOINT_STATE.name),
                            ("motor", topics.MOTOR_JOINT_STATE.name)):
        requests = [(topics.SETPOINT.name, None), (topics.VALVE_COMMAND.name, None),
                    (joint, "position"), (joint, "velocity")]
        try:
            series = read_series_many(path, requests)
        except BagError as exc:
            if "not in bag" not in str(exc):
                raise
            last = exc
            continue
        t, r = series[requests[0]]
        if len(t) < 3:
            raise AnalysisError(f"bag {path} has fewer than 3 setpoint samples")

        def on_t(key: tuple[str, str | None], t: np.ndarray = t,
                 series: dict = series) -> np.ndarray:
            ts, vs = series[key]
            if len(ts) == 0:
                raise AnalysisError(f"bag {path} has no {key[0]} samples")
            return np.interp(t, ts, vs)

        u = on_t(requests[1])
        candidates = {"position": on_t(requests[2]), "velocity": on_t(requests[3])}
        if signal == "auto":
            signal_used = min(candidates, key=lambda k: float(np.mean(np.abs(r - candidates[k]))))
        else:
            signal_used = signal
        return ServoRun(t, r, candidates[signal_used], u, signal_used, actuator)
    raise AnalysisError(f"bag {path} is not a servo run: {last}")
