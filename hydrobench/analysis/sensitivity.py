"""Which parameters a bench output depends on: one-at-a-time elasticities, Morris, Sobol.

Parameters are bench keys, dotted (``fluid.bulk_modulus``, ``valve.tau``,
``friction.coulomb_force``), or short names that name one key (``bulk_modulus``, ``tau``)
or the slides' symbols (``friction.FC``, ``FS``, ``vs``, ``b``). A metric is
``signal:name``: a recorded signal (position, velocity, p_a, p_b, p_load, spool, command,
effort, q_a ...) and a step metric of :mod:`hydrobench.analysis.metrics` (rise_time,
overshoot, settling_time, steady_state_error, iae, ise, itae, peak_command) or a statistic
(final, max, min, mean, rms, peak_to_peak). Step metrics take the first step of the
setpoint (servo) or of the stimulus (open loop, target = the output's final value).

* one at a time: the elasticity E = (dM/M)/(dp/p) by central differences of +-delta;
* Morris (elementary effects, mu* and sigma; Campolongo's mu* ranks the factors) and
  Sobol (first-order and total indices) over +-range around the nominal values, with SALib
  when installed; Morris falls back to the built-in design below without it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError
from hydrobench.analysis.metrics import METRIC_NAMES, step_metrics
from hydrobench.analysis.parallel import Workers, evaluate_many
from hydrobench.config.bench import BENCH
from hydrobench.config.schema import Field, Section

STATISTICS = ("final", "max", "min", "mean", "rms", "peak_to_peak")
SYMBOLS = {
    "friction.fc": "friction.coulomb_force", "friction.fs": "friction.static_force",
    "friction.vs": "friction.stribeck_velocity", "friction.b": "friction.viscous",
    "fc": "friction.coulomb_force", "fs": "friction.static_force",
    "vs": "friction.stribeck_velocity", "beta": "fluid.bulk_modulus",
    "be": "fluid.bulk_modulus",
}
"""Symbols of the slides and the chapter for bench keys (case-insensitive)."""

Model = Callable[[np.ndarray], float]
"""Metric of a run from parameter values (SI, in the order of the names)."""
Progress = Callable[[int, int], None]


def _numeric_keys(section: Section = BENCH, prefix: str = "") -> list[str]:
    keys = []
    for name, entry in section.fields.items():
        dotted = f"{prefix}{name}"
        if isinstance(entry, Section):
            keys.extend(_numeric_keys(entry, dotted + "."))
        elif isinstance(entry, Field) and entry.kind not in ("choice", "string", "bool"):
            keys.append(dotted)
    return keys


NUMERIC_KEYS = tuple(_numeric_keys())


def resolve_parameter(name: str) -> str:
    """The dotted bench key that ``name`` means (see the module docstring)."""
    key = name.strip()
    if key in NUMERIC_KEYS:
        return key
    if key.lower() in SYMBOLS:
        return SYMBOLS[key.lower()]
    matches = [k for k in NUMERIC_KEYS if k.endswith("." + key)]
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        raise AnalysisError(f"parameter {name!r} is ambiguous: {', '.join(matches)}")
    raise AnalysisError(f"unknown bench parameter {name!r} (numeric keys such as "
                        "fluid.bulk_modulus, valve.tau, friction.coulomb_force, cylinder.mass)")


def parse_parameters(text: str) -> list[str]:
    """Comma-separated parameter names to dotted keys (duplicates refused)."""
    names = [n for n in (part.strip() for part in text.split(",")) if n]
    if not names:
        raise AnalysisError("give at least one parameter")
    keys = [resolve_parameter(n) for n in names]
    if len(set(keys)) != len(keys):
        raise AnalysisError(f"a parameter is listed twice: {', '.join(keys)}")
    return keys


def get_parameter(bench: dict[str, Any], key: str) -> float:
    """SI value of ``key`` in a validated bench."""
    value: Any = bench
    for part in key.split("."):
        value = value[part]
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        raise AnalysisError(f"bench parameter {key} has no numeric value ({value!r})")
    return float(value)


def with_parameters(scenario: Any, values: dict[str, float]) -> Any:
    """A copy of ``scenario`` whose bench has ``values`` (dotted key -> SI) set."""
    bench = copy.deepcopy(scenario.bench)
    for key, value in values.items():
        section = bench
        parts = key.split(".")
        for part in parts[:-1]:
            section = section[part]
        if not math.isfinite(value):
            raise AnalysisError(f"{key} = {value!r} is not finite")
        section[parts[-1]] = float(value)
    return replace(scenario, bench=bench)


@dataclass(frozen=True)
class MetricSpec:
    """``signal:name`` of a run's metric."""

    signal: str
    name: str

    @classmethod
    def parse(cls, text: str) -> MetricSpec:
        """From 'signal:name' (e.g. 'position:overshoot')."""
        from hydrobench.analysis.linear import SIGNALS

        signal, sep, name = text.partition(":")
        signal, name = signal.strip(), name.strip()
        signals = (*SIGNALS, "command")
        if not sep or signal not in signals:
            raise AnalysisError(f"metric must be signal:name with a signal of "
                                f"{', '.join(signals)}; got {text!r}")
        if name not in METRIC_NAMES and name not in STATISTICS:
            raise AnalysisError(f"unknown metric {name!r}; choose from "
                                f"{', '.join((*METRIC_NAMES, *STATISTICS))}")
        return cls(signal, name)

    def __str__(self) -> str:
        return f"{self.signal}:{self.name}"


def _first_window(scenario: Any, t: np.ndarray) -> tuple[float, float]:
    from hydrobench.control.stimuli import event_times

    events = [e for e in event_times(scenario.stimulus, scenario.duration) if 0.0 < e < t[-1]]
    if not events:
        return float(t[0]), float(t[-1])
    end = events[1] if len(events) > 1 else float(t[-1])
    return events[0], end


def evaluate(recording: Any, scenario: Any, spec: MetricSpec) -> float:
    """The metric ``spec`` of a run's recording (hydrobench.simulation.offline.Recording)."""
    t = recording["time"]
    y = recording["p_a"] - recording["p_b"] if spec.signal == "p_load" else recording[spec.signal]
    if spec.name in STATISTICS:
        return {"final": lambda: float(y[-1]), "max": lambda: float(np.max(y)),
                "min": lambda: float(np.min(y)), "mean": lambda: float(np.mean(y)),
                "rms": lambda: float(np.sqrt(np.mean(y * y))),
                "peak_to_peak": lambda: float(np.ptp(y))}[spec.name]()
    start, end = _first_window(scenario, t)
    window = (t >= start - 1e-12) & (t <= end + 1e-12)
    before = max(int(np.argmax(window)) - 1, 0)
    window[before] = True
    u = recording["command"][window]
    if scenario.closed_loop:
        m = step_metrics(t[window], y[window], recording["setpoint"][window], u, start=start)
    else:
        tail = t[window] >= t[window][-1] - 0.05 * (end - start)
        m = step_metrics(t[window], y[window], None, u, start=start,
                         target=float(np.mean(y[window][tail])))
    return float(getattr(m, spec.name))


@dataclass(frozen=True)
class ScenarioModel:
    """The metric of a run of ``scenario`` as a function of the values of ``keys`` (SI);
    picklable, so that its runs can go to a process pool or a Dask cluster."""

    scenario: Any
    keys: tuple[str, ...]
    spec: MetricSpec
    method: str | None = None

    def __call__(self, values: np.ndarray) -> float:
        from hydrobench.simulation.offline import run

        changed = with_parameters(self.scenario,
                                  dict(zip(self.keys, map(float, values), strict=True)))
        return evaluate(run(changed, method=self.method, progress=False), changed, self.spec)


def scenario_model(scenario: Any, keys: list[str], spec: MetricSpec, *,
                   method: str | None = None) -> Model:
    """The metric of a run of ``scenario`` as a function of the values of ``keys`` (SI)."""
    return ScenarioModel(scenario, tuple(keys), spec, method)


@dataclass(frozen=True)
class OATResult:
    """One-at-a-time sensitivities around the nominal point."""

    names: list[str]
    nominal: np.ndarray
    metric_nominal: float
    delta: float
    low: np.ndarray
    """metric at p (1 - delta)"""
    high: np.ndarray
    """metric at p (1 + delta)"""

    @property
    def elasticity(self) -> np.ndarray:
        """(dM/M)/(dp/p) by central differences (NaN where M = 0)."""
        if self.metric_nominal == 0.0:
            return np.full(len(self.names), np.nan)
        return (self.high - self.low) / (2.0 * self.delta * self.metric_nominal)

    @property
    def log_derivative(self) -> np.ndarray:
        """dM/d(ln p), metric units per relative change of the parameter."""
        return (self.high - self.low) / (2.0 * self.delta)


def one_at_a_time(model: Model, names: list[str], nominal: np.ndarray, *, delta: float = 0.05,
                  progress: Progress | None = None, workers: Workers | None = None
                  ) -> OATResult:
    """Metric at the nominal point and with each parameter alone at (1 +- delta) times."""
    if not 0.0 < delta < 1.0:
        raise AnalysisError("delta must lie in (0, 1)")
    nominal = np.asarray(nominal, dtype=float)
    points = [nominal.copy()]
    for i in range(len(names)):
        for sign in (-1.0, 1.0):
            x = nominal.copy()
            x[i] *= 1.0 + sign * delta
            points.append(x)
    y = np.array(evaluate_many(model, points, workers, progress), dtype=float)
    return OATResult(list(names), nominal, float(y[0]), delta, y[1::2].copy(), y[2::2].copy())


@dataclass(frozen=True)
class GlobalResult:
    """A global sensitivity measure per parameter (Morris mu*, sigma or Sobol S1, ST)."""

    method: str
    names: list[str]
    measures: dict[str, np.ndarray]
    runs: int
    backend: str

    def ranking(self) -> list[str]:
        """Parameter names, most influential first (by mu* or ST)."""
        key = "mu_star" if self.method == "morris" else "ST"
        order = np.argsort(-np.nan_to_num(self.measures[key], nan=-np.inf))
        return [self.names[i] for i in order]


def _bounds(nominal: np.ndarray, spread: float) -> np.ndarray:
    if not 0.0 < spread < 1.0:
        raise AnalysisError("the sampling range must lie in (0, 1) of the nominal values")
    lo, hi = nominal * (1.0 - spread), nominal * (1.0 + spread)
    return np.column_stack([np.minimum(lo, hi), np.maximum(lo, hi)])


def _evaluate_all(model: Model, x: np.ndarray, progress: Progress | None,
                  workers: Workers | None) -> np.ndarray:
    return np.array(evaluate_many(model, list(x), workers, progress), dtype=float)


def _morris_design(k: int, trajectories: int, levels: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Morris's one-step-at-a-time trajectories on the unit cube: (points, step signs)."""
    delta = levels / (2.0 * (levels - 1))
    grid = np.arange(levels // 2) / (levels - 1)
    points, moves = [], []
    for _ in range(trajectories):
        x = rng.choice(grid, size=k)
        order = rng.permutation(k)
        traj = [x.copy()]
        for j in order:
            step = delta if x[j] + delta <= 1.0 + 1e-12 else -delta
            x = x.copy()
            x[j] += step
            traj.append(x)
        points.append(np.array(traj))
        moves.append(order)
    return np.array(points), np.array(moves)


def morris(model: Model, names: list[str], nominal: np.ndarray, *, spread: float = 0.2,
           trajectories: int = 10, levels: int = 4, seed: int = 1,
           progress: Progress | None = None, workers: Workers | None = None) -> GlobalResult:
    """Morris elementary effects over nominal (1 +- spread): mu*, mu and sigma per parameter,
    in metric units per full range of the parameter. SALib when installed, else built in."""
    if trajectories < 2 or levels < 2 or levels % 2:
        raise AnalysisError("Morris needs at least 2 trajectories and an even number of levels")
    nominal = np.asarray(nominal, dtype=float)
    bounds = _bounds(nominal, spread)
    k = len(names)
    try:
        from SALib.analyze import morris as morris_analyze
        from SALib.sample import morris as morris_sample
    except ImportError:
        rng = np.random.default_rng(seed)
        unit, order = _morris_design(k, trajectories, levels, rng)
        x = bounds[:, 0] + unit.reshape(-1, k) * (bounds[:, 1] - bounds[:, 0])
        y = _evaluate_all(model, x, progress, workers).reshape(trajectories, k + 1)
        effects = np.empty((trajectories, k))
        for r in range(trajectories):
            for step, j in enumerate(order[r]):
                dx = unit[r, step + 1, j] - unit[r, step, j]
                effects[r, j] = (y[r, step + 1] - y[r, step]) / dx
        measures = {"mu_star": np.mean(np.abs(effects), axis=0),
                    "mu": np.mean(effects, axis=0), "sigma": np.std(effects, axis=0, ddof=1)}
        return GlobalResult("morris", list(names), measures, len(x), "built-in")
    problem = {"num_vars": k, "names": list(names), "bounds": bounds.tolist()}
    x = morris_sample.sample(problem, trajectories, num_levels=levels, seed=seed)
    y = _evaluate_all(model, x, progress, workers)
    si = morris_analyze.analyze(problem, x, y, num_levels=levels, seed=seed)
    measures = {name: np.asarray(si[name]) for name in ("mu_star", "mu", "sigma",
                                                         "mu_star_conf")}
    return GlobalResult("morris", list(names), measures, len(x), "SALib")


def sobol(model: Model, names: list[str], nominal: np.ndarray, *, spread: float = 0.2,
          samples: int = 64, seed: int = 1, progress: Progress | None = None,
          workers: Workers | None = None) -> GlobalResult:
    """Sobol first-order (S1) and total (ST) indices over nominal (1 +- spread), SALib's
    Saltelli design with ``samples`` base points (samples (2k + 2) runs)."""
    try:
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import sobol as sobol_sample
    except ImportError as exc:
        raise AnalysisError("Sobol indices need SALib (pip install SALib); Morris works "
                            "without it") from exc
    nominal = np.asarray(nominal, dtype=float)
    problem = {"num_vars": len(names), "names": list(names),
               "bounds": _bounds(nominal, spread).tolist()}
    if samples < 2 or samples & (samples - 1):
        raise AnalysisError("Sobol base samples must be a power of 2")
    x = sobol_sample.sample(problem, samples, calc_second_order=True, seed=seed)
    y = _evaluate_all(model, x, progress, workers)
    si = sobol_analyze.analyze(problem, y, calc_second_order=True, seed=seed)
    measures = {"S1": np.asarray(si["S1"]), "ST": np.asarray(si["ST"]),
                "S1_conf": np.asarray(si["S1_conf"]), "ST_conf": np.asarray(si["ST_conf"])}
    return GlobalResult("sobol", list(names), measures, len(x), "SALib")
