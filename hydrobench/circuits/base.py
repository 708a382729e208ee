"""What every test circuit shares: input tables, offline (Radau) and real-time runs.

A circuit is a compiled right-hand side ``rhs(t, y, p, tt, uu, dy, out)`` (states y,
parameter vector p, inputs as a piecewise-linear table tt, uu[k] interpolated inside the
kernel, derivatives into dy and algebraic outputs into out) and a compiled projection
``project(y, p)`` that puts states that stepped past a boundary back on it.

Offline runs integrate with scipy ``solve_ivp`` (BDF by default) segment by segment
between the input table's breakpoints, projecting at each segment end; inside a
segment the bounded rates of the kernels keep the boundaries. Real-time runs use the
ROS2 fixed-step integrator of :mod:`stepper` at 0.2 ms, projecting after every step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from hydrobench.circuits.stepper import REALTIME_STEP, integrate
from hydrobench.model._jit import kernel
from hydrobench.model.errors import HydrobenchError
from hydrobench.model.orifice import turbulent_flow
from hydrobench.model.volume import pressure_rate_bounded

STEP_RISE = 1e-6
"""s: a step input is a ramp this short, so that the table stays a function of time."""


@kernel
def outlet_volume(bulk_modulus: float, volume: float, q1: float, k1: float, k2: float,
                  p2_state: float, dp0: float):
    """(p2' in Pa/s, Qe1, Qe2 in m^3/s) of the chapter's secondary volume (Eq. 2.75-2.76).

    ``p2' = Be / V (Q1 - Qe1 - Qe2)``, ``Qe1 = k1 sqrt(p2)``, ``Qe2 = k2 sqrt(p2)``: the
    valve's flow ``q1`` in, a load orifice k1 and a consumer k2 (m^3/(s Pa^0.5)) to tank;
    ``p2_state`` is the state (held at p2 >= 0).
    """
    p2 = max(p2_state, 0.0)
    qe1 = turbulent_flow(k1, p2, dp0)
    qe2 = turbulent_flow(k2, p2, dp0)
    rate = pressure_rate_bounded(bulk_modulus, volume, q1 - qe1 - qe2, 0.0, p2_state, 0.0)
    return rate, qe1, qe2


def sweep_chart(build: Callable[..., Circuit], sweep_inputs: Callable[..., tuple],
                values: dict, areas: Sequence[float] | None = None) -> list[tuple[float, Result]]:
    """(At, result) of a flow control valve's slow sweep for each throttle area At m^2
    (default: the file's ``throttle_areas``), each from the valve settled at its start."""
    rig = values["test_circuit"]
    runs = []
    for at in rig["throttle_areas"] if areas is None else areas:
        circuit = build(values, sweep_inputs(values, at), throttle=at).settled(0.2)
        runs.append((at, circuit.offline(rig["ramp_time"], 801, max_step=0.01)))
    return runs


class CircuitError(HydrobenchError):
    """An offline integration of a test circuit failed."""


def input_table(points: Sequence[tuple[float, Sequence[float]]]) -> tuple[np.ndarray, np.ndarray]:
    """(tt, uu) of piecewise-linear inputs from (time, [u0, u1, ...]) points.

    Two points at the same time make a step (the second value follows STEP_RISE later).
    """
    times: list[float] = []
    values: list[list[float]] = []
    for t, u in points:
        t = float(t)
        if times and t <= times[-1]:
            t = times[-1] + STEP_RISE
        times.append(t)
        values.append([float(v) for v in u])
    return np.array(times), np.ascontiguousarray(np.array(values).T)


@dataclass
class Result:
    """Samples of a run: times, states (rows = samples) and algebraic outputs."""

    t: np.ndarray
    y: np.ndarray
    out: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def __getitem__(self, name: str) -> np.ndarray:
        """A state or output column by name."""
        if name in self.state_names:
            return self.y[:, self.state_names.index(name)]
        return self.out[:, self.output_names.index(name)]


@dataclass
class Circuit:
    """A test circuit ready to run: kernels, parameters, inputs, initial state, scales."""

    name: str
    rhs: Callable[..., None]
    project: Callable[..., None]
    params: np.ndarray
    tt: np.ndarray
    uu: np.ndarray
    y0: np.ndarray
    scales: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._dy = np.empty(len(self.state_names))
        self._out = np.empty(max(1, len(self.output_names)))

    def f(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt at (t, y) as a new array."""
        if y.dtype != np.float64 or not y.flags.c_contiguous:
            y = np.ascontiguousarray(y, dtype=np.float64)
        self.rhs(t, y, self.params, self.tt, self.uu, self._dy, self._out)
        return self._dy.copy()

    def outputs(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Algebraic outputs at each sample (rows)."""
        dy = np.empty(len(self.state_names))
        out = np.empty(max(1, len(self.output_names)))
        rows = np.empty((len(t), len(self.output_names)))
        for i, (ti, yi) in enumerate(zip(t, y, strict=True)):
            self.rhs(float(ti), np.ascontiguousarray(yi), self.params, self.tt, self.uu, dy, out)
            rows[i] = out[: len(self.output_names)]
        return rows

    def _project(self, y: np.ndarray) -> None:
        self.project(y, self.params)

    def offline(self, t_end: float, samples: int = 2001, *, method: str = "BDF",
                rtol: float = 1e-7, max_step: float = np.inf) -> Result:
        """Integrate to ``t_end`` with solve_ivp; ``samples`` equally spaced output times."""
        from scipy.integrate import solve_ivp  # 0.7 s to import: only offline runs need it

        t_eval = np.linspace(0.0, t_end, samples)
        breaks = np.unique(np.concatenate(([0.0], self.tt[(self.tt > 0.0) & (self.tt < t_end)],
                                           [t_end])))
        y = np.array(self.y0, dtype=np.float64)
        self._project(y)
        times, states = [], []
        atol = self.scales * 1e-7
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            inside = t_eval[(t_eval >= a) & (t_eval < b)]
            sol = solve_ivp(self.f, (a, b), y, method=method, rtol=rtol, atol=atol,
                            t_eval=np.concatenate((inside, [b])), max_step=max_step)
            if sol.status != 0:
                raise CircuitError(f"{self.name}: offline integration failed at t = "
                                   f"{sol.t[-1] if sol.t.size else a:.6g} s: {sol.message}")
            seg = sol.y.T.copy()
            for row in seg:
                self._project(row)
            times.append(sol.t[:-1])
            states.append(seg[:-1])
            y = seg[-1].copy()
        times.append(np.array([t_end]))
        states.append(y[None, :])
        t = np.concatenate(times)
        ys = np.concatenate(states)
        return Result(t, ys, self.outputs(t, ys), self.state_names, self.output_names)

    def realtime(self, t_end: float, *, step: float = REALTIME_STEP, every: int = 1) -> Result:
        """Integrate to ``t_end`` with the fixed-step ROS2 integrator at ``step`` s,
        keeping every ``every``-th step."""
        t, ys = integrate(self.rhs, self.project, self.y0, self.params, self.tt, self.uu, t_end,
                          scales=self.scales, step=step, every=every,
                          n_out=len(self.output_names))
        return Result(t, ys, self.outputs(t, ys), self.state_names, self.output_names)

    def settled(self, duration: float) -> Circuit:
        """A copy starting from the state reached after ``duration`` s of the inputs held
        at their t = 0 values (a test starts from rest, as the chapter's figures do)."""
        held = self.with_inputs(np.array([0.0, duration]),
                                np.repeat(self.uu[:, :1], 2, axis=1))
        result = held.offline(duration, 2)
        start = self.with_inputs(self.tt, self.uu)
        start.y0 = result.y[-1].copy()
        return start

    def with_inputs(self, tt: np.ndarray, uu: np.ndarray) -> Circuit:
        """A copy of the circuit driven by another input table."""
        return Circuit(self.name, self.rhs, self.project, self.params.copy(), tt, uu,
                       self.y0.copy(), self.scales, self.state_names, self.output_names,
                       dict(self.bounds))
