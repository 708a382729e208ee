"""Least-squares fit of bench parameters to a measured run (scipy.optimize.least_squares).

The measured valve command is replayed into the model (held between samples, as the
plant holds it between ticks), so the fit identifies the plant whatever controller drove
the measurement. The residuals are the differences of the chosen signals (pressures,
position, velocity) at the measured times, each divided by its noise level (given, or
estimated from the scatter of the measurement's second differences). The Jacobian is by
central differences of 0.1 % (an inexact one moves the converged point; much smaller steps
see the numerical roughness that stick-slip friction gives the trajectories, not the
trend). The uncertainty of
the fitted values is the linearised one, cov = s^2 (J^T J)^-1 with the residual variance
s^2 = 2 cost/(n - p) (so a wrong noise level scales out).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from hydrobench.analysis import AnalysisError
from hydrobench.analysis.sensitivity import get_parameter, with_parameters

FIT_SIGNALS = ("p_a", "p_b", "position", "velocity")
DEFAULT_SIGNALS = {"cylinder": ("p_a", "p_b", "position"), "motor": ("p_a", "p_b", "velocity")}
"""What a bench measures: pressures and the cylinder's position (its velocity is derived,
so it is not independent data) or the motor's tacho speed."""


@dataclass(frozen=True)
class Measurement:
    """A measured run: command and signals at common times (SI, pressures absolute Pa)."""

    time: np.ndarray
    command: np.ndarray
    signals: dict[str, np.ndarray]


def read_measurement(path: str | os.PathLike[str], actuator: str) -> Measurement:
    """Command, pressures and joint state of a bench bag, on the command's time stamps."""
    from hydrobench.io import read_series_many, topics
    from hydrobench.io.samples import joint_topic

    joint = joint_topic(actuator)
    requests = [(topics.VALVE_COMMAND.name, None), (topics.PRESSURE_A.name, None),
                (topics.PRESSURE_B.name, None), (joint, "position"), (joint, "velocity")]
    series = read_series_many(path, requests)
    t, u = series[requests[0]]
    if len(t) < 10:
        raise AnalysisError(f"bag {path} has fewer than 10 valve commands to replay")
    if np.any(np.diff(t) <= 0.0):
        raise AnalysisError(f"bag {path}: valve command time stamps do not increase")
    signals = {}
    for key, name in zip(requests[1:], FIT_SIGNALS, strict=True):
        ts, vs = series[key]
        if len(ts):
            signals[name] = np.interp(t, ts, vs)
    return Measurement(t - t[0], u, signals)


def replay(scenario: Any, measurement: Measurement) -> dict[str, np.ndarray]:
    """The model's signals with the measured command replayed (bench at rest at the start).

    Always with the fixed-step integrator: its result is a smooth function of the
    parameters, which the finite-difference Jacobian of the fit needs (an adaptive step
    sequence changes with them).
    """
    from hydrobench.simulation.plant import Plant

    plant = Plant(scenario.bench, initial_command=float(measurement.command[0]))
    plant.integrator.method = "fixed"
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
class FitResult:
    """Fitted parameters, their standard errors and the before/after comparison."""

    keys: list[str]
    initial: np.ndarray
    fitted: np.ndarray
    std: np.ndarray
    correlation: np.ndarray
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

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "parameters": [
                {"key": k, "initial": float(a), "fitted": float(b), "std": float(s),
                 "relative_std": float(s / abs(b)) if b else None}
                for k, a, b, s in zip(self.keys, self.initial, self.fitted, self.std,
                                      strict=True)],
            "correlation": self.correlation.tolist(), "signals": self.signals,
            "noise": self.noise, "rms_before": self.rms_before, "rms_after": self.rms_after,
            "cost_before": self.cost_before, "cost_after": self.cost_after,
            "evaluations": self.evaluations, "success": self.success, "message": self.message,
        }


def parse_bounds(text: str | None, keys: list[str]) -> dict[str, tuple[float, float]]:
    """``key=lo:hi,...`` in SI (keys as for the parameters) to {dotted key: (lo, hi)}."""
    from hydrobench.analysis.sensitivity import resolve_parameter

    bounds: dict[str, tuple[float, float]] = {}
    if not text:
        return bounds
    for item in text.split(","):
        name, sep, span = item.partition("=")
        lo, sep2, hi = span.partition(":")
        try:
            low, high = float(lo), float(hi)
        except ValueError:
            low = high = math.nan
        if not sep or not sep2 or not low < high:
            raise AnalysisError(f"bound {item!r} must read key=low:high with low < high (SI)")
        key = resolve_parameter(name)
        if key not in keys:
            raise AnalysisError(f"bound for {key}, which is not fitted")
        bounds[key] = (low, high)
    return bounds


def fit(scenario: Any, measurement: Measurement, keys: list[str], *,
        signals: tuple[str, ...] | None = None, bounds: dict[str, tuple[float, float]] | None
        = None, noise: dict[str, float] | None = None, max_evaluations: int = 200,
        progress: Any = None) -> FitResult:
    """Fit ``keys`` (dotted bench keys) of ``scenario`` to ``measurement``.

    ``signals`` default to the bench's sensors (DEFAULT_SIGNALS) that vary in the measurement;
    ``bounds`` (SI) default to 0.1 to
    10 times the start values; ``noise`` per signal defaults to :func:`noise_level`.
    """
    if not keys:
        raise AnalysisError("give at least one parameter to fit")
    used = [s for s in (signals or DEFAULT_SIGNALS[scenario.actuator]) if s in measurement.signals
            and np.ptp(measurement.signals[s]) > 0.0]
    if signals and set(signals) - set(used):
        raise AnalysisError(f"signals not in the measurement or constant: "
                            f"{', '.join(sorted(set(signals) - set(used)))}")
    if not used:
        raise AnalysisError("the measurement has no varying signal to fit to")
    x0 = np.array([get_parameter(scenario.bench, k) for k in keys])
    if np.any(x0 <= 0.0):
        raise AnalysisError("fitted parameters must start from values > 0")
    bounds = bounds or {}
    lo = np.array([bounds.get(k, (0.1 * v, 10.0 * v))[0] for k, v in zip(keys, x0, strict=True)])
    hi = np.array([bounds.get(k, (0.1 * v, 10.0 * v))[1] for k, v in zip(keys, x0, strict=True)])
    if np.any(x0 <= lo) or np.any(x0 >= hi):
        raise AnalysisError("the start values must lie inside the bounds")
    sigma = {s: (noise or {}).get(s, noise_level(measurement.signals[s])) for s in used}
    count = [0]

    def simulate(z: np.ndarray) -> dict[str, np.ndarray]:
        changed = with_parameters(scenario, dict(zip(keys, z * x0, strict=True)))
        return replay(changed, measurement)

    def residuals(z: np.ndarray) -> np.ndarray:
        count[0] += 1
        if progress:
            progress(count[0])
        sim = simulate(z)
        return np.concatenate([(sim[s] - measurement.signals[s]) / sigma[s] for s in used])

    z0 = np.ones(len(keys))
    before = simulate(z0)
    r0 = np.concatenate([(before[s] - measurement.signals[s]) / sigma[s] for s in used])
    sol = least_squares(residuals, z0, bounds=(lo / x0, hi / x0), x_scale="jac",
                        jac="3-point", diff_step=1e-3, max_nfev=max_evaluations, method="trf")
    after = simulate(sol.x)
    n, p = len(sol.fun), len(keys)
    s2 = 2.0 * sol.cost / max(n - p, 1)
    jtj = sol.jac.T @ sol.jac
    try:
        cov = s2 * np.linalg.inv(jtj)
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.nan)
    std_z = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std_z, std_z)

    def rms(sim: dict[str, np.ndarray]) -> dict[str, float]:
        return {s: float(np.sqrt(np.mean((sim[s] - measurement.signals[s]) ** 2))) for s in used}

    return FitResult(
        keys=list(keys), initial=x0, fitted=sol.x * x0, std=std_z * x0, correlation=corr,
        signals=used, noise=sigma, rms_before=rms(before), rms_after=rms(after),
        cost_before=0.5 * float(r0 @ r0), cost_after=float(sol.cost), evaluations=count[0],
        message=str(sol.message), success=bool(sol.success), before=before, after=after)


def write_bench(scenario: Any, values: dict[str, float], path: str | os.PathLike[str]) -> Path:
    """Write the scenario's bench file with ``values`` (dotted key -> SI) set, in SI units.

    The scenario's own ``bench_overrides`` are merged in, so the file alone describes the
    fitted bench; it is checked by loading it back.
    """
    import yaml

    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import deep_merge, load, load_yaml
    from hydrobench.config.units import si_unit

    raw_scenario = load_yaml(scenario.file)
    bench_file = Path(scenario.file).parent / raw_scenario.get("bench", "../bench.yaml")
    data = deep_merge(load_yaml(bench_file), raw_scenario.get("bench_overrides") or {})
    for key, value in values.items():
        entry = BENCH.entry(key)
        unit = si_unit(entry.kind) if entry.kind != "number" else ""
        section = data
        parts = key.split(".")
        for part in parts[:-1]:
            section = section.setdefault(part, {})
        section[parts[-1]] = f"{value:.9g} {unit}".strip() if unit not in ("", "1") else float(
            f"{value:.9g}")
    out = Path(path)
    header = (f"# Bench fitted by `hydrobench fit` to a measurement of scenario {scenario.name}\n"
              f"# (from {bench_file}); fitted: {', '.join(values)} (SI units).\n")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(header + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    load(out, BENCH)
    return out
