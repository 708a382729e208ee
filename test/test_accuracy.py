"""The real-time (fixed-step) and offline (adaptive) integrators against a tight reference.

The reference is scipy's Radau at rtol 1e-9 on the same right-hand side, integrated
piecewise between the stimulus events; it shares the equations, not the integrator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrobench.config.scenario import load_scenario
from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.simulation.offline import make_plant, run
from hydrobench.solver.rosenbrock import reference_atol

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"



@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray]:
    scenario = load_scenario(SCENARIOS / "open_loop_step.yaml")
    plant = make_plant(scenario)
    params, edges = plant.params, plant.integrator.edges
    out = np.empty(L.N_OUT)

    def rhs(_t: float, y: np.ndarray, u: float) -> np.ndarray:
        dy = np.empty(L.N_STATE)
        bench_rhs(y, u, params, edges, dy, out)
        return dy

    grid = np.round(np.arange(0, 6001) * 1e-3, 9)
    pieces = [(0.0, 2.923, 0.0), (2.923, 4.117, -2.0), (4.117, 6.0, 0.0)]
    y = plant.state.copy()
    atol = reference_atol()
    rows = []
    for start, end, u in pieces:
        inside = grid[(grid >= start) & (grid <= end)]
        sol = solve_ivp(rhs, (start, end), y, method="Radau", rtol=1e-9, atol=atol,
                        t_eval=inside, args=(u,))
        assert sol.success
        rows.append(sol.y if end == 6.0 else sol.y[:, :-1])
        y = sol.y[:, -1]
    return grid, np.concatenate(rows, axis=1)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["fixed", "adaptive"])
def test_open_loop_step_within_half_a_percent_of_full_range(reference, method: str) -> None:
    grid, ref = reference
    rec = run(load_scenario(SCENARIOS / "open_loop_step.yaml"), method=method, progress=False)
    assert np.allclose(rec["time"], grid)
    for name, index in (("p_a", L.PA), ("p_b", L.PB), ("position", L.X)):
        full_range = np.ptp(ref[index])
        worst = np.max(np.abs(rec[name] - ref[index]))
        assert worst <= 0.005 * full_range, f"{name}: {worst:.4g} > 0.5 % of {full_range:.4g}"
