"""The bench integrator as a small stateful object: call :meth:`advance` once per tick.

The plant node, ``hydrobench simulate`` and the analysis tools all drive the
model through this class, so they integrate identically. Its kernels come from
:func:`hydrobench.solver.aot.kernels`: the ahead-of-time compiled library when it is
built, else the same functions compiled by numba on first use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrobench.model import layout as L
from hydrobench.model.errors import HydrobenchError
from hydrobench.solver import rosenbrock as ros
from hydrobench.solver.aot import kernels

FIXED = "fixed"
ADAPTIVE = "adaptive"

_STATUS_TEXT = {
    ros.NOT_FINITE: "a state became NaN or infinite",
    ros.RUNAWAY: "a state ran away (pressure above 1e10 Pa or speed above 1e3 m/s)",
    ros.STEP_UNDERFLOW: "the adaptive step size fell below 1e-14 s",
}


class SolverError(HydrobenchError):
    """The integration failed; carries the time and the state where it did."""

    def __init__(self, problem: str, time: float, state: np.ndarray) -> None:
        named = ", ".join(f"{n}={v:.6g}" for n, v in zip(L.STATE_NAMES, state, strict=True))
        super().__init__(f"solver stopped at t = {time:.6f} s: {problem}; state: {named}")
        self.time = time
        self.state = state.copy()


@dataclass
class SolverStats:
    """Counters of the integration so far (for diagnostics and benchmarks)."""

    steps: int = 0
    rejected: int = 0
    calls: int = 0


class Integrator:
    """Fixed-step (real time) or adaptive (offline) RODAS3 integration of the bench.

    ``params`` and ``edges`` come from :func:`hydrobench.model.params.pack`;
    ``state`` is the initial state (copied). ``step`` is the fixed sub-step in s (and
    the adaptive mode's largest step tick by tick); ``rtol`` the adaptive tolerance and
    ``max_step`` its largest step in a whole-run schedule (:meth:`run_schedule`).
    """

    def __init__(self, params: np.ndarray, edges: np.ndarray, state: np.ndarray, *,
                 method: str = FIXED, step: float = 1e-4, rtol: float = 1e-6,
                 max_step: float = 0.02, time: float = 0.0) -> None:
        if method not in (FIXED, ADAPTIVE):
            raise ValueError(f"method must be {FIXED!r} or {ADAPTIVE!r}")
        self.params = np.ascontiguousarray(params, dtype=np.float64)
        self.edges = np.ascontiguousarray(edges, dtype=np.float64)
        self.state = np.array(state, dtype=np.float64)
        self.outputs = np.zeros(L.N_OUT)
        self.time = float(time)
        self.method = method
        self.step = float(step)
        self.rtol = float(rtol)
        self.max_step = float(max_step)
        self.stats = SolverStats()
        self._kernels = kernels()
        self._h_next = self.step
        self._schedule_h = 0.0
        self.evaluate(0.0)

    def evaluate(self, command: float) -> None:
        """Refresh :attr:`outputs` for the current state without advancing."""
        self._kernels.advance_fixed(self.state, self.time, self.time, self.step, command,
                                    self.params, self.edges, self.outputs)

    def advance(self, t_end: float, command: float) -> None:
        """Integrate to ``t_end`` s holding the valve command ``command`` V (zero-order hold).

        Raises :class:`SolverError` with the time and state if the integration fails;
        the state is then left as it was at the failure.
        """
        if self.method == FIXED:
            status, reached, steps = self._kernels.advance_fixed(
                self.state, self.time, t_end, self.step, command, self.params, self.edges,
                self.outputs)
            rejected = 0
        else:
            status, reached, h_next, steps, rejected = self._kernels.advance_adaptive(
                self.state, self.time, t_end, self._h_next, self.step, command, self.params,
                self.edges, self.rtol, self.outputs)
            self._h_next = h_next if h_next > 0.0 else self.step
        self.stats.steps += steps
        self.stats.rejected += rejected
        self.stats.calls += 1
        if status != ros.OK:
            raise SolverError(_STATUS_TEXT.get(status, f"status {status}"), reached, self.state)
        self.time = float(t_end)

    def run_schedule(self, times: np.ndarray, commands: np.ndarray, record: np.ndarray,
                     loads: np.ndarray | None = None,
                     resume: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Advance through ``times`` (s, starting at the current time) holding
        ``commands[i]`` (and ``loads[i]``, the load stimulus in N or N m, if given) over
        [times[i], times[i+1]]; return the (states, outputs) rows at the times flagged in
        ``record``. Same arithmetic as calling :meth:`advance` per interval, without the
        Python round trip. ``resume``: the adaptive integrator goes on with the step size
        the previous call ended with (a schedule cut where the command changes then
        integrates as the whole one would).
        """
        times = np.ascontiguousarray(times, dtype=np.float64)
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        loads = np.ascontiguousarray(np.empty(0) if loads is None else loads,
                                     dtype=np.float64)
        record = np.ascontiguousarray(record, dtype=np.bool_)
        rows = int(record.sum())
        states = np.empty((rows, L.N_STATE))
        outputs = np.empty((rows, L.N_OUT))
        h_max = self.max_step if self.method == ADAPTIVE else self.step
        status, failed, steps, rejected, _, h_next = self._kernels.integrate_schedule(
            self.state, times, commands, loads, record, h_max, self.method == ADAPTIVE,
            self.rtol, self.params, self.edges, states, outputs,
            self._schedule_h if resume and self._schedule_h > 0.0 else h_max)
        self._schedule_h = h_next
        self.stats.steps += steps
        self.stats.rejected += rejected
        self.stats.calls += 1
        if status != ros.OK:
            raise SolverError(_STATUS_TEXT.get(status, f"status {status}"),
                              float(times[failed + 1]), self.state)
        self.time = float(times[-1])
        self.outputs[:] = outputs[-1] if rows else self.outputs
        return states, outputs
