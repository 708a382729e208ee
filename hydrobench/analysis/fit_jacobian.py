"""The Jacobian of a fit's residuals: 3-point differences on common steps in one compiled
call per record (``batched``, the default), or of whole separate runs (``central``).

Both take scipy's '3-point' points (:func:`_difference_points`: z +- h e_j, h 0.1 % of
z_j, one-sided next to a bound) and its differences.

``central`` (the first method): 2 p independent adaptive runs at a tight tolerance (rtol
1e-7), since two runs apart choose their own steps and the step-size control's error
(about rtol) must stay far below the change a 0.1 % step makes; each run starts with its
own rest state (``Plant.settle``: a march to rest and a root finder, about 0.1 s).

``batched``: the nominal and its 2 p perturbed parameter sets of a record run in one
compiled call (:func:`hydrobench.solver.batch.integrate_batch`) on common steps under
one step-size control, so that each differs from the nominal only by its parameters'
effect, smoothly (internal numerical differentiation): no step-control noise in the
differences, at any tolerance, so these runs go at rtol 1e-6 (BATCH_RTOL; the
residuals themselves at the fit's rtol, see hydrobench.analysis.fit). Each
perturbed set starts from its rest state solved by the root finder from the nominal's
(``Plant.settle`` with a guess, no march). Sets whose schedule differs from the
nominal's (a fitted dead time moves the valve's switching times) or whose active states
differ run standalone, each against a standalone nominal, at rtol 1e-9.

The perturbed sets of a record go in chunks of whole columns, at most CHUNK_COLUMNS
(both points of a column in one chunk, so that each difference is taken on one step
sequence), whichever workers run them: the chunks are what a pool or a Dask cluster
spreads, and since the split does not depend on the workers, every run of the fit gives
the serial floats. The nominal is integrated in a chunk only where a column of it is
one-sided (its difference needs f(z) on the chunk's steps); a chunk of central columns
builds the nominal's plant only for its rest state (from the cache: the residuals at z
settled it) and integrates its 2 k perturbed sets alone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError

JACOBIANS = ("batched", "central")
"""The fit's Jacobian methods (module docstring); the first is the default."""
BATCH_RTOL = 1e-6
"""Tolerance of the batched Jacobian's runs."""
APART_RTOL = 1e-9
"""Tolerance of the members that cannot share the nominal's steps."""
DIFF_STEP = 1e-3
"""Relative step of the finite differences (of the scaled parameters)."""
CHUNK_COLUMNS = 4
"""Most Jacobian columns (two perturbed parameter sets each) run in one batched call
(module docstring)."""


def check_jacobian(name: str) -> None:
    """Raise AnalysisError unless ``name`` is one of JACOBIANS."""
    if name not in JACOBIANS:
        raise AnalysisError(f"jacobian must be one of {', '.join(JACOBIANS)}, got {name!r}")


def _difference_points(z: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                       columns: Sequence[int] | None = None
                       ) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """The points of a 3-point finite-difference Jacobian at ``z`` inside the bounds, as
    scipy's '3-point' with ``rel_step`` DIFF_STEP takes them: step h = DIFF_STEP |z|,
    central where both sides fit, else one-sided towards the farther bound (z + h, z + 2h
    with h at most half the room) or central on the room there is. Returns the points, two
    per column in order, and per column (column, 0 central / 1 one-sided); ``columns``:
    only these (default: all), the others' columns of J are then zero."""
    points, steps = [], []
    for j in (range(z.size) if columns is None else columns):
        h = DIFF_STEP * abs(float(z[j])) or DIFF_STEP
        below, above = float(z[j] - lo[j]), float(hi[j] - z[j])
        kind = 0
        if not (below >= h and above >= h):
            kind = 1
            h = min(h, 0.5 * above) if above >= below else -min(h, 0.5 * below)
            if abs(h) <= min(above, below):
                h, kind = min(above, below), 0
        offsets = (h, -h) if kind == 0 else (h, 2.0 * h)
        for d in offsets:
            point = z.copy()
            point[j] += d
            points.append(point)
        steps.append((j, kind))
    return points, steps


def _difference_column(z: np.ndarray, points: list[np.ndarray], k: int,
                       step: tuple[int, int], a: np.ndarray, b: np.ndarray,
                       f0: Callable[[], np.ndarray]) -> np.ndarray:
    """Column ``step`` (the k-th of :func:`_difference_points`) from the residuals ``a``,
    ``b`` at its two points: (f+ - f-) / (z+ - z-) central, else (-3 f0 + 4 f1 - f2) / 2h
    (second-order one-sided; ``f0()`` the residuals at z), with the steps as the
    floating-point points hold them."""
    j, kind = step
    if kind == 0:
        return (a - b) / (points[2 * k][j] - points[2 * k + 1][j])
    return (-3.0 * f0() + 4.0 * a - b) / (2.0 * (points[2 * k][j] - z[j]))


def _difference_jacobian(z: np.ndarray, f0: np.ndarray, points: list[np.ndarray],
                         f: list[np.ndarray], steps: list[tuple[int, int]]) -> np.ndarray:
    """J from the residuals ``f0`` at z and ``f`` at :func:`_difference_points` (zero
    where it took no column)."""
    jac = np.zeros((f0.size, z.size))
    for k, step in enumerate(steps):
        jac[:, step[0]] = _difference_column(z, points, k, step, f[2 * k], f[2 * k + 1],
                                             lambda: f0)
    return jac


def batch_items(z: np.ndarray, points: list[np.ndarray], steps: list[tuple[int, int]],
                records: int) -> list[tuple[tuple[np.ndarray, ...], int, bool]]:
    """The work of one batched Jacobian: per record, the columns (``steps``, two
    ``points`` each, as :func:`_difference_points` gives them) in runs of at most
    CHUNK_COLUMNS consecutive ones (as even as can be), each with the nominal ``z`` first:
    ((z, point, ...), record, lead), ``lead`` true where a column of the chunk is
    one-sided, so that the nominal is integrated with it."""
    chunks = max(1, -(-len(steps) // CHUNK_COLUMNS))
    split = np.array_split(np.arange(len(steps)), chunks)
    return [((z, *(points[q] for k in part for q in (2 * k, 2 * k + 1))), i,
             any(steps[k][1] for k in part))
            for i in range(records) for part in split if part.size]


def gather(results: list[list[dict[str, np.ndarray] | None]],
           items: list[tuple[tuple[np.ndarray, ...], int, bool]], records: int,
           columns: int) -> list[tuple[list[Any] | None, list[Any], list[Any]]]:
    """Per column, from the results of :func:`batch_items`' ``items`` (in their order):
    (the nominal's signals per record from the column's own chunk, or None where the
    chunk did not integrate it; the first point's per record; the second point's)."""
    found: list[list[tuple[Any, Any, Any]]] = [[] for _ in range(columns)]
    for i in range(records):
        column = 0
        for (zs, record, _), sims in zip(items, results, strict=True):
            if record != i:
                continue
            for k in range((len(zs) - 1) // 2):
                found[column + k].append((sims[0], sims[1 + 2 * k], sims[2 + 2 * k]))
            column += (len(zs) - 1) // 2
    out = []
    for per_record in found:
        nominal = [n for n, _, _ in per_record]
        out.append((None if any(n is None for n in nominal) else nominal,
                    [a for _, a, _ in per_record], [b for _, _, b in per_record]))
    return out


def chunked_jacobian(z: np.ndarray, points: list[np.ndarray], steps: list[tuple[int, int]],
                     runs: list[tuple[list[Any] | None, list[Any], list[Any]]],
                     stack: Callable[[list[Any]], np.ndarray]) -> np.ndarray:
    """J from the per-column runs of :func:`gather` (``stack`` makes a residual vector of
    a list of per-record signals): (f+ - f-) / (z+ - z-) central, else
    (-3 f0 + 4 f1 - f2) / 2h with f0 the nominal on the column's own steps; zero columns
    where ``steps`` take none."""
    columns = []
    for k, (step, (nominal, first, second)) in enumerate(zip(steps, runs, strict=True)):

        def f0(nominal: list[Any] | None = nominal) -> np.ndarray:
            assert nominal is not None, "a one-sided column's chunk integrates the nominal"
            return stack(nominal)

        columns.append(_difference_column(z, points, k, step, stack(first), stack(second),
                                          f0))
    jac = np.zeros((columns[0].size, z.size))
    for (j, _), column in zip(steps, columns, strict=True):
        jac[:, j] = column
    return jac


def scaled_scenario(base: Any, keys: Sequence[str], z: np.ndarray,
                    scale: Sequence[float]) -> Any:
    """``base`` with the parameters ``keys`` at the scaled point ``z`` (x = scale z)."""
    from hydrobench.analysis.sensitivity import with_parameters

    return with_parameters(base, {k: float(v) * s for k, v, s in
                                  zip(keys, z, scale, strict=True)})


@dataclass(frozen=True)
class Driving:
    """How a fit drives the model by a record (``fit``'s functions, handed down so that
    this module does not import it): ``driven(scenario, measurement)`` the scenario
    driven by the record's command, ``spool_driven(scenario, measurement)`` the record
    whose command is its measured spool, and the ``signals`` a replay gives back."""

    driven: Callable[[Any, Any], Any]
    spool_driven: Callable[[Any, Any], Any]
    signals: tuple[str, ...]


def batch_replay(scenarios: Sequence[Any], measurement: Any, rtol: float, driving: Driving,
                 input_spool: bool = False, lead: bool = True
                 ) -> list[dict[str, np.ndarray] | None]:
    """The record ``measurement`` replayed under each of ``scenarios`` (the first the
    nominal) as ``fit.replay`` does, on common steps (module docstring); the signals of
    each, in order. Without ``lead`` the nominal only gives the others' rest-state guess
    and schedule: it is not integrated, and its place in the result is None."""
    from hydrobench.model import layout as L
    from hydrobench.simulation.offline import make_plant
    from hydrobench.solver.aot import batch_kernel
    from hydrobench.solver.integrator import ADAPTIVE, SolverError
    from hydrobench.solver.rosenbrock import OK, active_states

    if input_spool:
        measurement = driving.spool_driven(scenarios[0], measurement)
    plants = []
    for k, scenario in enumerate(scenarios):
        plant = make_plant(driving.driven(scenario, measurement),
                           rest_guess=plants[0].state if k else None)
        if input_spool:
            plant.impose_spool()
        plants.append(plant)
    n = len(measurement.time)
    every = np.ones(n, dtype=bool)
    plans = [p.schedule(measurement.time, measurement.command, every) for p in plants]
    nominal = plans[0]
    active = active_states(plants[0].params)

    def shared(plan: tuple, plant: Any) -> bool:
        same = all(np.array_equal(a, b) for a, b in zip(plan[:3], nominal[:3], strict=True))
        loads = (plan[3] is None) == (nominal[3] is None) and (
            plan[3] is None or np.array_equal(plan[3], nominal[3]))
        return (same and loads and plant.integrator.edges.shape
                == plants[0].integrator.edges.shape
                and np.array_equal(active_states(plant.params), active))

    def columns(plant: Any, states: np.ndarray, outputs: np.ndarray) -> dict[str, np.ndarray]:
        cols = plant.columns(measurement.time, measurement.command, states, outputs)
        return {name: cols[name] for name in driving.signals}

    if not all(shared(plan, plant) for plan, plant in zip(plans, plants, strict=True)):
        found: list[dict[str, np.ndarray] | None] = []
        for plan, plant in zip(plans, plants, strict=True):
            plant.integrator.method = ADAPTIVE
            plant.integrator.rtol = APART_RTOL
            found.append(columns(plant, *plant.integrator.run_schedule(*plan)))
        return found
    times, applied, record, loads = nominal
    run = plants if lead else plants[1:]
    y = np.stack([p.state for p in run])
    params = np.stack([p.params for p in run])
    edges = np.stack([p.integrator.edges for p in run])
    rows = int(record.sum())
    states = np.empty((len(run), rows, L.N_STATE))
    outputs = np.empty((len(run), rows, L.N_OUT))
    status, failed, member, _, _ = batch_kernel()(
        y, np.ascontiguousarray(times), np.ascontiguousarray(applied),
        np.empty(0) if loads is None else np.ascontiguousarray(loads),
        np.ascontiguousarray(record), plants[0].integrator.max_step, rtol, params, edges,
        states, outputs)
    if status != OK:
        shown = member if lead else member + 1  # its index among ``scenarios``
        raise SolverError(f"the Jacobian's run of parameter set {shown} failed (status "
                          f"{status})", float(times[failed + 1]), y[member])
    results = [columns(plant, states[k], outputs[k]) for k, plant in enumerate(run)]
    return results if lead else [None, *results]


@dataclass(frozen=True)
class BatchReplay:
    """A chunk of a batched Jacobian (:func:`batch_items`): the record ``i`` at the
    scaled points ``zs`` (x = scale z; the nominal first, integrated with ``lead``);
    picklable for a pool or Dask."""

    scenario: Any
    records: tuple[Any, ...]
    keys: tuple[str, ...]
    scale: tuple[float, ...]
    rtol: float
    driving: Driving
    input_spool: bool = False

    def __call__(self, item: tuple[tuple[np.ndarray, ...], int, bool]
                 ) -> list[dict[str, np.ndarray] | None]:
        zs, i, lead = item
        record = self.records[i]
        base = record.scenario or self.scenario
        scenarios = [scaled_scenario(base, self.keys, z, self.scale) for z in zs]
        return batch_replay(scenarios, record, self.rtol, self.driving, self.input_spool,
                            lead)
