"""The march to rest that starts a placed-components bench's root finder (Plant._march_to_rest).

It is error-controlled (rtol 1e-6) since session 13 (it was 10 000 fixed 0.2 ms steps). The bench is
the float-centre, pressure-compensated crane of test_calibration_end_to_end.py, with a
counterbalance valve and its damped pilot, so every placed state (compensator spools, line
nodes, pilot) is marched. The reference is scipy's Radau at rtol 1e-10 on the same
right-hand side with the piston held the same way, over the same 2 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_calibration_end_to_end import HIDDEN, _scenario

from hydrobench.analysis.sensitivity import with_parameters
from hydrobench.config.bench import placed_values
from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.model.params import pack
from hydrobench.simulation import plant as PL
from hydrobench.simulation.plant import Plant
from hydrobench.solver.rosenbrock import reference_atol


def _start(plant: Plant, bench: dict) -> tuple[np.ndarray, list[int], np.ndarray]:
    """The unsettled state, the free states and their scales, as Plant._solve_rest has them."""
    y = pack(bench, placed_values(bench)).initial_state.copy()
    y[L.U] = y[L.RAMP] = y[L.PLAY] = 0.0
    free = plant._free_states()
    return y, free, plant._REST_SCALE[free]


def _radau_march(plant: Plant, y: np.ndarray) -> np.ndarray:
    """The march's end state by Radau at rtol 1e-10: piston held (mass 1e12, v = 0)."""
    held = plant.params.copy()
    held[L.MASS] = 1e12
    edges, out = plant.integrator.edges, np.empty(L.N_OUT)
    z = y.copy()
    z[L.V] = 0.0

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        dy = np.empty(L.N_STATE)
        bench_rhs(s, s[L.U], held, edges, dy, out)
        return dy

    sol = solve_ivp(rhs, (0.0, PL.MARCH_S), z, method="Radau", rtol=1e-10,
                    atol=reference_atol(1e-10))
    assert sol.success
    return sol.y[:, -1]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize("factors", [(1.0, 1.0, 1.0, 1.0), (2.0, 0.5, 2.0, 0.5)])
def test_the_march_ends_where_a_tight_reference_does(tmp_path: Path,
                                                     factors: tuple[float, ...]) -> None:
    scenario = with_parameters(_scenario(tmp_path), {k: f * v for (k, v), f in
                                                     zip(HIDDEN.items(), factors, strict=True)})
    plant = Plant(scenario.bench)
    y, free, scale = _start(plant, scenario.bench)
    assert free[-1] >= L.X_PRV                     # placed components: the march is used
    marched = plant._march_to_rest(y.copy(), free, scale) * scale
    reference = _radau_march(plant, y)[free]
    moved = np.abs(reference - y[free]) > 1e-3 * scale
    assert moved.sum() >= 3                        # the march does move the bench
    np.testing.assert_allclose(marched, reference, rtol=1e-6, atol=1e-6 * scale.min())
