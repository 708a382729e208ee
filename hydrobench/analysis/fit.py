"""Least-squares fit of any numeric bench parameter to measured runs (scipy least_squares).

The parameters are dotted keys (:mod:`hydrobench.config.parameters`): bench keys, each valve
edge's K values and lap (``valve.edges.pa.k_zero``, the slides' separate PA and AT leakage
orifices), placed components' parameters (``lines.a.counterbalance.setting``), the initial
position, any numeric leaf the schema holds. Several records are fitted at once to one
parameter set, over a chosen time window.

Each record's measured valve command is replayed into the model (held between samples, as
the plant holds it between ticks; the bench at rest under the first command), so the fit
identifies the plant whatever controller drove the measurement. With ``input_spool`` the
record's measured spool position drives the hydraulics instead (mapped back through the
spool sensor and smoothed, :func:`hydrobench.simulation.measured_input.measured_spool`; the
valve's dead time, ramp, hysteresis and spool dynamics bypassed): the hydraulics are
calibrated apart from the valve, whose dynamics are then fitted to the ``spool`` signal.
The residuals are the differences of the chosen signals (pressures, position, velocity,
flows, spool) at the measured times inside the window, each divided by its noise level
(given, or estimated from the scatter of the measurement's second differences), under a
loss rho (linear, or robust 'soft_l1', 'huber', 'cauchy' with the scale ``f_scale`` in
noise levels: far from the solution a robust loss takes every residual for an outlier and
may stall, so start it near, e.g. from a linear-loss fit).

The Jacobian (:mod:`hydrobench.analysis.fit_jacobian`) is by default ``batched``: per
record one compiled call runs each parameter perturbed by 0.1 % on common steps, so
their differences are the parameters' effect alone and its runs go at ``rtol`` 1e-6.
``central`` is the first method: scipy's 3-point differences of 2 p whole adaptive runs
at ``rtol`` 1e-7, where the step error of each run, about rtol, stays three decades below
the change the step makes. The residuals themselves go at ``rtol`` 1e-7 with either: the
common steps take the step-size control's noise out of the differences, not out of a
residual, and at 1e-6 the cost of the float-centre, pressure-compensated crane of
test/test_calibration_end_to_end.py moved by up to 2x between parameter sets 1e-5 apart
(at 1e-7 by 0.3 %); so both methods minimise the same function. Either way the
runs (and the records of each) are independent: with ``workers`` they run at once.

The solve (:mod:`hydrobench.analysis.fit_stages`): scipy's trust-region reflective
least squares, stopped once a step gains less than a tenth of a standard deviation's
worth of cost; where a counterbalance valve's setting and pilot ratio are both fitted,
in two stages by Levenberg-Marquardt (the ratio held first, then all keys).

Validation records (``validate``) are never used by the fit: after it, each is replayed
on its own measured command with the start and the fitted parameters (the same replay, so
in the same Workers), and its NRMSE per signal, over the same window, tells how the fitted
model predicts a run it was not fitted to.

Uncertainty: the linearised one at the solution, cov = s^2 (J^T J)^-1 with J the
Jacobian of the (loss-weighted) residuals and s^2 = sum(w f^2)/(n - p) the residual variance,
w = rho'(f^2) the loss's weights (1 for the linear loss), so a wrong noise level scales
out. Correlations |r| > 0.95 mean that the data cannot tell the two parameters apart.
"""

from __future__ import annotations

import math
import os
import time as _time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import fit_jacobian as FJ
from hydrobench.analysis import fit_stages as FS
from hydrobench.analysis.fit_jacobian import DIFF_STEP as DIFF_STEP
from hydrobench.analysis.fit_jacobian import _difference_jacobian, _difference_points
from hydrobench.analysis.parallel import Session, Workers
from hydrobench.analysis.sensitivity import get_parameter, with_parameters
from hydrobench.config.ranges import physical_ranges, range_warnings

FIT_SIGNALS = ("p_a", "p_b", "p_port_a", "p_port_b", "p_pilot_a", "p_pilot_b", "p_supply",
               "p_tank", "position", "velocity", "effort", "spool", "command", "q_a", "q_b",
               "q_supply", "q_tank", "friction", "power", "work")
"""Signals a fit may compare: every Sample field but time (simulation.plant.Sample;
kept literal here so that importing the fit does not load the plant). The replayed input
(REPLAYED_INPUT) is the model's own input, so it cannot be one of them."""
REPLAYED_INPUT = "command"
"""The record's signal the model is driven by (:func:`driven`)."""
DEFAULT_SIGNALS = {"cylinder": ("p_a", "p_b", "position"), "motor": ("p_a", "p_b", "velocity"),
                   "valve_test": ("q_a", "q_b", "q_supply", "q_tank")}
"""What a bench measures: pressures and the cylinder's position (its velocity is derived,
so it is not independent data) or the motor's tacho speed; a valve test its flows."""
LOSSES = ("linear", "soft_l1", "huber", "cauchy")
CORRELATION_LIMIT = 0.95
RTOL = 1e-7
_OPEN_LOOP = {"position_servo": "open_loop", "motor_velocity_servo": "motor_open_loop",
              "motor_position_servo": "motor_open_loop"}


@dataclass(frozen=True)
class Measurement:
    """A measured run: command and signals at common times (SI, pressures absolute Pa)."""

    time: np.ndarray
    command: np.ndarray
    signals: dict[str, np.ndarray]
    name: str = "measurement"
    scenario: Any = None
    """The scenario the record was taken under, where it differs from the fit's (e.g. a valve
    test at other held port pressures); the same bench parameters are fitted to all."""


def read_measurement(path: str | os.PathLike[str], actuator: str,
                     mapping: str | os.PathLike[str] | None = None) -> Measurement:
    """Command and sensor signals of a bag (or a CSV/.mat export with its ``mapping``), on
    the command's time stamps, from its first command; signals the record lacks (an
    imported measurement has no flows) are simply absent."""
    from hydrobench.io.measurements import read_measurement as read_run

    series = read_run(path, mapping, actuator=actuator).series()
    return measurement_from_series(series, os.fspath(path))


def measurement_from_series(series: Mapping[str, tuple[np.ndarray, np.ndarray]],
                            name: str) -> Measurement:
    """A :class:`Measurement` from (times s, SI values) per signal: every signal on the
    command's time stamps, time zero at the first command."""
    if "command" not in series:
        raise AnalysisError(f"{name} holds no valve command to replay")
    t, u = (np.asarray(a, dtype=float) for a in series["command"])
    if len(t) < 10:
        raise AnalysisError(f"{name} has fewer than 10 valve commands to replay")
    if np.any(np.diff(t) <= 0.0):
        raise AnalysisError(f"{name}: valve command time stamps do not increase")
    signals = {key: np.interp(t, *series[key]) for key in FIT_SIGNALS
               if key in series and len(series[key][0])}
    return Measurement(t - t[0], u, signals, name)


def as_measurement(record: Any) -> Measurement:
    """``record`` as a :class:`Measurement`: one already, or anything with ``series()``
    (a read :class:`~hydrobench.io.measurements.MeasuredRun`, a simulated ``Run``)."""
    if isinstance(record, Measurement):
        return record
    if hasattr(record, "series"):
        return measurement_from_series(record.series(), str(getattr(record, "path", "run")))
    raise AnalysisError(f"cannot fit to {type(record).__name__}: give a measurement or a run")


def driven(scenario: Any, measurement: Measurement) -> Any:
    """``scenario`` driven open loop by the measured command (the Sampled stimulus)."""
    from hydrobench.control.stimuli import Sampled

    return replace(scenario, circuit=_OPEN_LOOP.get(scenario.circuit, scenario.circuit),
                   controller=None, stimulus=Sampled(measurement.time, measurement.command),
                   duration=float(measurement.time[-1]))


def spool_driven(scenario: Any, measurement: Measurement) -> Measurement:
    """``measurement`` whose command is its measured spool position, the true one (mapped
    back through ``scenario``'s spool sensor, smoothed): what ``input_spool`` replays."""
    from hydrobench.simulation.measured_input import InputError, measured_spool

    if "spool" not in measurement.signals:
        raise AnalysisError(f"{measurement.name} holds no spool position to drive the "
                            "hydraulics by (input_spool); map it as signals.spool")
    try:
        spool = measured_spool(scenario.bench, measurement.time, measurement.signals["spool"])
    except InputError as exc:
        raise AnalysisError(f"{measurement.name}: {exc}") from None
    # held over each interval at its mean (the centre of the line between its samples): a
    # second-order hold of the measured spool, without the half-sample lag of a plain hold
    spool[:-1] = 0.5 * (spool[:-1] + spool[1:])
    return replace(measurement, command=spool)


def replay(scenario: Any, measurement: Measurement, *, method: str = "adaptive",
           rtol: float = RTOL, input_spool: bool = False) -> dict[str, np.ndarray]:
    """The model's signals at the measured times with the measured command replayed (with
    ``input_spool`` the measured spool position imposed, see :func:`spool_driven`)."""
    from hydrobench.simulation.offline import make_plant

    if input_spool:
        measurement = spool_driven(scenario, measurement)
    plant = make_plant(driven(scenario, measurement))
    if input_spool:
        plant.impose_spool()
    plant.integrator.method = method
    plant.integrator.rtol = rtol
    cols = plant.run_schedule(measurement.time, measurement.command,
                              np.ones(len(measurement.time), dtype=bool))
    return {name: cols[name] for name in FIT_SIGNALS}


def noise_level(x: np.ndarray) -> float:
    """Noise standard deviation from the median absolute second difference (white noise:
    the second difference has variance 6 sigma^2); floored at 1e-6 of the signal's range."""
    d2 = np.diff(np.asarray(x, dtype=float), 2)
    sigma = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    return max(sigma, 1e-6 * float(np.ptp(x)), 1e-300)


@dataclass(frozen=True)
class RunFit:
    """One record of a fit (or a validation record): its times, the window mask, measured,
    before and after, and the NRMSE per signal over the window before and after."""

    name: str
    time: np.ndarray
    mask: np.ndarray
    measured: dict[str, np.ndarray]
    before: dict[str, np.ndarray]
    after: dict[str, np.ndarray]
    nrmse_before: dict[str, float]
    nrmse_after: dict[str, float]


@dataclass(frozen=True)
class FitResult:
    """Fitted parameters, their standard errors and correlations, the before/after runs."""

    keys: list[str]
    initial: np.ndarray
    fitted: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
    bounds: list[tuple[float, float]]
    signals: list[str]
    noise: dict[str, float]
    rms_before: dict[str, float]
    rms_after: dict[str, float]
    cost_before: float
    cost_after: float
    evaluations: int
    message: str
    success: bool
    before: dict[str, np.ndarray]
    after: dict[str, np.ndarray]
    runs: list[RunFit] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    on_bound: list[str] = field(default_factory=list)
    loss: str = "linear"
    window: tuple[float, float] | None = None
    seconds: float = 0.0
    validation: list[RunFit] = field(default_factory=list)
    """The validation records (not fitted to) replayed with the start and fitted values."""
    input_spool: bool = False

    @property
    def values(self) -> dict[str, float]:
        """{key: fitted SI value}."""
        return {k: float(v) for k, v in zip(self.keys, self.fitted, strict=True)}

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        def finite(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "parameters": [
                {"key": k, "initial": float(a), "fitted": float(b), "std": finite(s),
                 "relative_std": finite(s / abs(b)) if b else None,
                 "bounds": [float(lo), float(hi)], "on_bound": k in self.on_bound}
                for k, a, b, s, (lo, hi) in zip(self.keys, self.initial, self.fitted,
                                                self.std, self.bounds, strict=True)],
            "correlation": [[finite(c) for c in row] for row in self.correlation],
            "signals": self.signals, "noise": self.noise, "rms_before": self.rms_before,
            "rms_after": self.rms_after, "cost_before": self.cost_before,
            "cost_after": self.cost_after, "evaluations": self.evaluations,
            "success": self.success, "message": self.message, "warnings": self.warnings,
            "loss": self.loss, "window": list(self.window) if self.window else None,
            "seconds": self.seconds, "input_spool": self.input_spool,
            "records": [{"name": r.name, "nrmse_before": r.nrmse_before,
                         "nrmse_after": r.nrmse_after} for r in self.runs],
            "validation": [{"name": r.name, "nrmse_before": r.nrmse_before,
                            "nrmse_after": r.nrmse_after} for r in self.validation],
        }


def parse_bounds(text: str | None, keys: list[str]) -> dict[str, tuple[float, float]]:
    """``key=low:high,...`` to {dotted key: (low, high)} SI; plain numbers are SI, quantities
    take their unit ('lines.a.counterbalance.setting=80bar:200bar')."""
    from hydrobench.analysis.sensitivity import resolve_parameter
    from hydrobench.config.parameters import ParameterError, parse_value

    bounds: dict[str, tuple[float, float]] = {}
    if not text:
        return bounds
    for item in text.split(","):
        name, sep, span = item.partition("=")
        lo, sep2, hi = span.partition(":")
        if not sep or not sep2:
            raise AnalysisError(f"bound {item!r} must read key=low:high")
        key = resolve_parameter(name)
        if key not in keys:
            raise AnalysisError(f"bound for {key}, which is not fitted")
        try:
            low, high = parse_value(key, lo), parse_value(key, hi)
        except ParameterError as exc:
            raise AnalysisError(f"bound {item!r}: {exc}") from None
        if not low < high:
            raise AnalysisError(f"bound {item!r}: low must be below high")
        bounds[key] = (low, high)
    return bounds


def parse_window(text: str | None) -> tuple[float, float] | None:
    """'t0:t1' (s, or with a unit: '2 s:12 s') to (t0, t1); None for None."""
    from hydrobench.config.units import UnitError, to_si

    if not text:
        return None
    lo, sep, hi = text.partition(":")
    try:
        window = (to_si(lo.strip() or "0", "time"), to_si(hi.strip() or "inf", "time")
                  if hi.strip() not in ("", "inf") else math.inf)
    except UnitError as exc:
        raise AnalysisError(f"--window {text!r}: {exc}") from None
    if not sep or not window[0] < window[1]:
        raise AnalysisError(f"--window {text!r} must read t0:t1 with t0 < t1 (s)")
    return window


def _loss_weights(loss: str, f: np.ndarray, f_scale: float) -> np.ndarray:
    """rho'(z), z = (f/f_scale)^2, of scipy's losses: the weight each residual keeps."""
    z = (f / f_scale) ** 2
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    return np.ones_like(f)


def _scales(keys: list[str], x0: np.ndarray, bounds: dict[str, tuple[float, float]],
            ranges: Mapping[str, Any] | None = None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scale, low, high) per parameter: x = scale z. Bounds: the given ones, else the key's
    documented physical range where the start lies in it (``ranges``, key ->
    :class:`~hydrobench.config.ranges.PhysicalRange`), else 0.1 to 10 times the start."""
    scale, low, high = [], [], []
    for key, v in zip(keys, x0, strict=True):
        documented = (ranges or {}).get(key)
        if key in bounds:
            lo, hi = bounds[key]
        elif documented is not None and documented.contains(v):
            lo, hi = documented.low, documented.high
        elif v != 0.0:
            lo, hi = sorted((0.1 * v, 10.0 * v))
        else:
            raise AnalysisError(f"{key} starts at 0 and has no documented range: give its "
                                "--bounds")
        if not (lo <= v <= hi and lo < hi):
            raise AnalysisError(f"the start value of {key} ({v:.6g} SI) must lie inside its "
                                f"bounds ({lo:.6g} .. {hi:.6g})")
        scale.append(abs(v) if v != 0.0 else max(abs(lo), abs(hi)))
        low.append(lo)
        high.append(hi)
    return np.array(scale), np.array(low), np.array(high)


def _nrmse(t: np.ndarray, mask: np.ndarray, measured: dict[str, np.ndarray],
           sim: dict[str, np.ndarray], signals: Sequence[str]) -> dict[str, float]:
    from hydrobench.analysis.compare import metrics

    return {s: metrics(t[mask], measured[s][mask], sim[s][mask]).nrmse for s in signals}


def _window_mask(record: Measurement, window: tuple[float, float] | None) -> np.ndarray:
    """The samples of ``record`` inside ``window`` (s of its own time; None: all), at
    least 10 of them."""
    lo, hi = window or (-math.inf, math.inf)
    mask = (record.time >= lo) & (record.time <= hi)
    if mask.sum() < 10:
        raise AnalysisError(f"{record.name}: fewer than 10 samples inside the window")
    return mask


def _until(record: Measurement, end: int) -> Measurement:
    """``record`` cut after its first ``end`` samples (the replay needs time and command)."""
    if end >= len(record.time):
        return record
    return replace(record, time=record.time[:end], command=record.command[:end],
                   signals={s: v[:end] for s, v in record.signals.items()})


@dataclass(frozen=True)
class _Replay:
    """One model run of a fit: record ``i`` replayed with the scaled parameters ``z``
    (x = scale z); picklable, so that the runs can go to a pool or a Dask cluster."""

    scenario: Any
    records: tuple[Measurement, ...]
    keys: tuple[str, ...]
    scale: tuple[float, ...]
    method: str
    rtol: float
    input_spool: bool = False

    def __call__(self, item: tuple[np.ndarray, int]) -> dict[str, np.ndarray]:
        z, i = item
        record = self.records[i]
        return replay(FJ.scaled_scenario(record.scenario or self.scenario, self.keys, z,
                                         self.scale), record,
                      method=self.method, rtol=self.rtol, input_spool=self.input_spool)


def fit(scenario: Any, measurement: Any | Sequence[Any], keys: list[str], *,
        signals: tuple[str, ...] | None = None,
        bounds: dict[str, tuple[float, float]] | None = None,
        noise: dict[str, float] | None = None, window: tuple[float, float] | None = None,
        loss: str = "linear", f_scale: float = 3.0, method: str = "adaptive",
        rtol: float | None = None, max_evaluations: int = 200,
        progress: Callable[[int], None] | None = None,
        workers: Workers | None = None, validate: Any | Sequence[Any] = (),
        input_spool: bool = False, jacobian: str = FJ.JACOBIANS[0]) -> FitResult:
    """Fit ``keys`` (dotted keys) of ``scenario`` to one or several measurements (each a
    :class:`Measurement`, a read measurement or a simulated run; see :func:`as_measurement`).

    ``signals`` default to the bench's sensors (DEFAULT_SIGNALS) that vary in every
    measurement; ``bounds`` (SI) to each key's documented physical range
    (:func:`hydrobench.config.ranges.physical_range`: the counterbalance valve's pilot ratio
    and setting, laps, curve shapes, flow curve points), else 0.1 to 10 times the start
    values; a value outside its documented range is warned of; ``noise`` per signal
    (SI) to :func:`noise_level` of each record; ``window`` (t0, t1) s of each record's own
    time (default: all of it); ``f_scale`` of a robust ``loss`` in noise levels.
    ``workers`` (:class:`~hydrobench.analysis.parallel.Workers`: local processes or a Dask
    cluster) run the records and the Jacobian's columns at once; the result is the serial
    one, bit for bit. ``progress(n)`` gets the parameter sets run so far.
    ``validate``: records (as ``measurement``) the fit does not use; each is replayed with
    the start and the fitted values afterwards (``FitResult.validation``), over the window,
    on the fitted signals, which it must hold; the fit itself is the one without them.

    Parameters
    ----------
    scenario:
        The loaded scenario whose bench holds the start values.
    measurement:
        One record or a list: a ``Measurement``, a read measurement (``MeasuredRun``) or
        a simulated ``Run``, each replayed with its own measured valve command.
    keys:
        Dotted keys to fit (``valve.tau``, ``friction.coulomb_force`` ...; any numeric key).
    signals:
        Signals compared (``p_a``, ``p_b``, ``position`` ...).
    bounds:
        Per key (low, high), SI.
    noise:
        Per signal, its noise level in SI units (the residuals' weight).
    window:
        (t0, t1) in s of each record's own time.
    loss:
        ``scipy.optimize.least_squares`` loss: 'linear', 'soft_l1', 'huber' or 'cauchy'.
    f_scale:
        Scale of a robust loss, in noise levels.
    method:
        Integrator of the replays: 'adaptive' or 'fixed'.
    rtol:
        Relative tolerance of the adaptive integrator's residual runs (default RTOL);
        the batched Jacobian's runs go at the looser of it and
        :data:`~hydrobench.analysis.fit_jacobian.BATCH_RTOL`.
    max_evaluations:
        Most residual evaluations the least-squares solver may take.
    progress:
        Called with the number of parameter sets run so far.
    workers:
        Local processes or a Dask cluster for the replays.
    validate:
        Records held out of the fit, replayed after it.
    input_spool:
        Drive each record's hydraulics by its measured spool position instead of its
        command (module docstring); the spool signal is then not fitted to.
    jacobian:
        'batched' (scipy's 3-point differences on the nominal's steps, one compiled call
        per chunk of columns) or 'central' (2 p whole runs),
        :mod:`~hydrobench.analysis.fit_jacobian`;
        central with the fixed-step ``method`` (smooth in the parameters by itself).

    Returns
    -------
    FitResult
        Fitted values (SI), standard deviations, correlations, NRMSE per record and signal
        before and after, warnings, and the validation records' NRMSE.
    """
    one = isinstance(measurement, Measurement) or hasattr(measurement, "series")
    records = [as_measurement(m) for m in ([measurement] if one else measurement)]
    if not keys:
        raise AnalysisError("give at least one parameter to fit")
    if not records:
        raise AnalysisError("give at least one measurement to fit to")
    FJ.check_jacobian(jacobian)
    if method != "adaptive":
        jacobian = "central"
    if rtol is None:
        rtol = RTOL
    batch_rtol = max(rtol, FJ.BATCH_RTOL)
    if loss not in LOSSES:
        raise AnalysisError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    kind = "valve_test" if scenario.circuit == "valve_test" else scenario.actuator
    if signals:
        _check_signals(signals, records)
    wanted = signals or DEFAULT_SIGNALS[kind]
    used = [s for s in wanted if all(s in m.signals and np.ptp(m.signals[s]) > 0.0
                                     for m in records)]
    if not used:
        raise AnalysisError("the measurements have no varying signal to fit to")
    masks = [_window_mask(m, window) for m in records]
    single = isinstance(validate, Measurement) or hasattr(validate, "series")
    checks = [as_measurement(m) for m in ([validate] if single else validate)]
    for m in checks:
        missing = [s for s in used if s not in m.signals]
        if missing:
            raise AnalysisError(f"validation record {m.name} holds no {', '.join(missing)}, "
                                "which the fit compares")
    check_masks = [_window_mask(m, window) for m in checks]
    if input_spool:
        if "spool" in (signals or ()):
            raise AnalysisError("driven by the measured spool (input_spool), the model's "
                                "spool is the record's: fit to other signals")
        for m in [*records, *checks]:
            if "spool" not in m.signals:
                raise AnalysisError(f"{m.name} holds no spool position to drive the "
                                    "hydraulics by (input_spool); map it as signals.spool")
    x0 = np.array([get_parameter(scenario.bench, k) for k in keys])
    ranges = physical_ranges(scenario.bench, keys)
    scale, lo, hi = _scales(keys, x0, bounds or {}, ranges)
    sigmas = [{s: (noise or {}).get(s) or noise_level(m.signals[s][mask]) for s in used}
              for m, mask in zip(records, masks, strict=True)]
    count = [0]
    # the fit's own runs stop at the window's end: what follows cannot change the residuals
    ends = [int(np.nonzero(mask)[0][-1]) + 1 for mask in masks]
    windowed = tuple(_until(m, end) for m, end in zip(records, ends, strict=True))
    n_rec = len(records)

    def simulate_many(points: list[np.ndarray], whole: bool = False
                      ) -> list[list[dict[str, np.ndarray]]]:
        """The records replayed at each point, spread over ``workers``, in order."""
        run_one = _Replay(scenario, tuple(records) if whole else windowed, tuple(keys),
                          tuple(scale.tolist()), method, rtol, input_spool)
        items = [(z, i) for z in points for i in range(n_rec)]
        flat = session.map(run_one, items)
        count[0] += len(points)
        if progress:
            progress(count[0])
        return [flat[k * n_rec:(k + 1) * n_rec] for k in range(len(points))]

    def simulate(z: np.ndarray, whole: bool = False) -> list[dict[str, np.ndarray]]:
        return simulate_many([z], whole)[0]

    def stack(sims: list[dict[str, np.ndarray]]) -> np.ndarray:
        return np.concatenate([(sim[s][:end][mask[:end]] - m.signals[s][mask]) / sigma[s]
                               for sim, m, mask, sigma, end in zip(sims, records, masks,
                                                                   sigmas, ends, strict=True)
                               for s in used])

    last: dict[bytes, np.ndarray] = {}

    def residuals(z: np.ndarray) -> np.ndarray:
        r = stack(simulate(z))
        last.clear()
        last[z.tobytes()] = r
        return r

    def central(z: np.ndarray, columns: Sequence[int] | None = None) -> np.ndarray:
        f0 = last.get(z.tobytes())
        if f0 is None:
            f0 = residuals(z)
        points, steps = _difference_points(z, lo / scale, hi / scale, columns)
        f = [stack(sims) for sims in simulate_many(points)]
        return _difference_jacobian(z, f0, points, f, steps)

    def batched(z: np.ndarray, columns: Sequence[int] | None = None) -> np.ndarray:
        points, steps = _difference_points(z, lo / scale, hi / scale, columns)
        run = FJ.BatchReplay(scenario, windowed, tuple(keys), tuple(scale.tolist()),
                             batch_rtol,
                             FJ.Driving(driven, spool_driven, FIT_SIGNALS), input_spool)
        items = FJ.batch_items(z, points, steps, n_rec)
        flat = session.map(run, items)
        count[0] += len(points) + any(lead for *_, lead in items)
        if progress:
            progress(count[0])
        return FJ.chunked_jacobian(z, points, steps, FJ.gather(flat, items, n_rec,
                                                                len(steps)), stack)

    started = _time.perf_counter()
    z0 = x0 / scale
    with Session(workers) as session:
        before = simulate(z0, whole=True)
        r0 = stack(before)
        sol = FS.solve(residuals, central if jacobian == "central" else batched, z0,
                       lo / scale, hi / scale, keys, r0.size, x_scale="jac",
                       max_nfev=max_evaluations, method="trf", loss=loss, f_scale=f_scale)
        after = simulate(sol.x, whole=True)
        seconds = _time.perf_counter() - started
        checked: list[dict[str, np.ndarray]] = []
        if checks:
            run_check = _Replay(scenario, tuple(checks), tuple(keys), tuple(scale.tolist()),
                                method, rtol, input_spool)
            checked = session.map(run_check, [(z, i) for z in (z0, sol.x)
                                              for i in range(len(checks))])
    fitted = sol.x * scale
    n, p = len(sol.fun), len(keys)
    weights = _loss_weights(loss, sol.fun, f_scale)
    s2 = float(np.sum(weights * sol.fun ** 2)) / max(n - p, 1)
    try:
        cov_z = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
    except np.linalg.LinAlgError:
        cov_z = np.full((p, p), np.nan)
    std_z = np.sqrt(np.clip(np.diag(cov_z), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_z / np.outer(std_z, std_z)
    warnings, on_bound = _diagnose(keys, fitted, lo, hi, corr, sol)
    final = physical_ranges(with_parameters(scenario, dict(zip(keys, fitted.tolist(),
                                                               strict=True))).bench,
                            keys, as_bounds=False)
    warnings += range_warnings(keys, x0, fitted, ranges, final, bounds or {})

    def pooled(sims: list[dict[str, np.ndarray]]) -> dict[str, float]:
        return {s: float(np.sqrt(np.mean(np.concatenate(
            [(sim[s] - m.signals[s])[mask] ** 2 for sim, m, mask in
             zip(sims, records, masks, strict=True)])))) for s in used}

    runs = [RunFit(m.name, m.time, mask, m.signals, b, a,
                   _nrmse(m.time, mask, m.signals, b, used),
                   _nrmse(m.time, mask, m.signals, a, used))
            for m, mask, b, a in zip(records, masks, before, after, strict=True)]
    n_check = len(checks)
    validation = [RunFit(m.name, m.time, mask, m.signals, b, a,
                         _nrmse(m.time, mask, m.signals, b, used),
                         _nrmse(m.time, mask, m.signals, a, used))
                  for m, mask, b, a in zip(checks, check_masks, checked[:n_check],
                                           checked[n_check:], strict=True)]
    return FitResult(
        keys=list(keys), initial=x0, fitted=fitted, std=std_z * scale, correlation=corr,
        bounds=list(zip(lo.tolist(), hi.tolist(), strict=True)), signals=used,
        noise=sigmas[0], rms_before=pooled(before), rms_after=pooled(after),
        cost_before=0.5 * float(r0 @ r0), cost_after=0.5 * float(sol.fun @ sol.fun),
        evaluations=count[0], message=str(sol.message), success=bool(sol.success),
        before=before[0], after=after[0], runs=runs, warnings=warnings, on_bound=on_bound,
        loss=loss, window=window, seconds=seconds, validation=validation,
        input_spool=input_spool)


def _diagnose(keys: list[str], fitted: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              corr: np.ndarray, sol: Any) -> tuple[list[str], list[str]]:
    """Warnings: parameter pairs the data cannot tell apart, parameters on a bound."""
    warnings, on_bound = [], []
    p = len(keys)
    for i in range(p):
        for j in range(i + 1, p):
            c = corr[i, j]
            if not math.isfinite(c) or abs(c) > CORRELATION_LIMIT:
                shown = f"{c:+.3f}" if math.isfinite(c) else "undefined"
                warnings.append(f"{keys[i]} and {keys[j]} cannot be told apart by these "
                                f"records (correlation {shown}): their errors move together; "
                                "fix one or add a record that separates them")
    for i, key in enumerate(keys):
        span = hi[i] - lo[i]
        side = None
        if sol.active_mask[i] < 0 or fitted[i] - lo[i] <= 1e-6 * span:
            side = "lower"
        elif sol.active_mask[i] > 0 or hi[i] - fitted[i] <= 1e-6 * span:
            side = "upper"
        if side:
            on_bound.append(key)
            warnings.append(f"{key} ends on its {side} bound "
                            f"({lo[i] if side == 'lower' else hi[i]:.6g} SI): the best value "
                            "may lie beyond it")
    return warnings, on_bound


def _check_signals(signals: Sequence[str], records: Sequence[Measurement]) -> None:
    """Raise AnalysisError naming each asked signal a fit cannot use and why: unknown, the
    replayed input itself, or absent or constant in a record (named)."""
    problems = []
    for s in dict.fromkeys(signals):
        if s not in FIT_SIGNALS:
            problems.append(f"{s}: not a bench signal (known: {', '.join(FIT_SIGNALS)})")
        elif s == REPLAYED_INPUT:
            problems.append(f"{s}: the input replayed into the model, not a signal to fit")
        else:
            problems += [f"{s}: not in {m.name}" if s not in m.signals else
                         f"{s}: constant in {m.name}" for m in records
                         if s not in m.signals or not np.ptp(m.signals[s]) > 0.0]
    if problems:
        raise AnalysisError("cannot fit to these signals: " + "; ".join(problems))


def fitted_scenario(scenario: Any, result: FitResult) -> Any:
    """``scenario`` with the fitted values set."""
    return with_parameters(scenario, result.values)
