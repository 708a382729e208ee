"""A load held by a counterbalance valve set below the load pressure (docs/stability.md).

The real crane's valve vents A and B to tank at rest (float centre), so the pilot is
gone and a counterbalance valve set below the load-holding pressure cannot hold: the
load sinks at the speed at which the valve, acting as a relief valve on line A, passes
the displaced oil. The step-size study of docs/stability.md: the real-time steps
(0.2 ms and 0.05 ms) against scipy's Radau at rtol 1e-8 on the same right-hand side;
an oscillation that a finer step or the reference does not show would be numerical.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrobench.config.components import COMPONENTS_DIR
from hydrobench.config.loader import load_yaml
from hydrobench.config.scenario import load_scenario
from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.simulation.plant import Plant
from hydrobench.solver.rosenbrock import reference_atol

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "counterbalance_load.yaml"
BAR = 1e5
T_END = 1.5
PROFILE = ((0.0, 0.2, 0.0), (0.2, 0.5, -1.5), (0.5, T_END, 0.0))
"""(start s, end s, command V): held, lowered, then left at 0 V."""


def _bench(friction: str = "stribeck") -> dict[str, Any]:
    bench = copy.deepcopy(load_scenario(SCENARIO).bench)
    if friction == "viscous":
        bench["friction"].update(static_force=0.0, coulomb_force=0.0)
    raw = load_yaml(str(COMPONENTS_DIR / "counterbalance_valve.yaml"))["valve"]
    bench["lines"]["a"]["counterbalance"] = {"parameters": dict(raw, setting="60 bar")}
    bench["valve"].update(centre="float", centre_lap=1.0)
    return bench


def _command(t: float) -> float:
    return next(u for a, b, u in PROFILE if a < t <= b or (t == 0.0 and a == 0.0))


def _fixed(step: float, friction: str = "stribeck") -> tuple[np.ndarray, np.ndarray, Plant]:
    bench = _bench(friction)
    bench["solver"].update(method="fixed", step=step)
    plant = Plant(bench)
    times = np.arange(1, int(round(T_END * 1000)) + 1) * 1e-3
    rows = [plant.state.copy()]
    for t in times:
        plant.advance(t, _command(t))
        rows.append(plant.state.copy())
    return np.concatenate(([0.0], times)), np.array(rows), plant


def radau_reference(plant: Plant, y0: np.ndarray, times: np.ndarray,
                    profile: tuple[tuple[float, float, float], ...]) -> np.ndarray:
    """States at ``times`` by scipy's Radau at rtol 1e-8 on the plant's right-hand side,
    piecewise over the (start, end, command) pieces of ``profile``."""
    p, edges = plant.params, plant.integrator.edges
    out = np.empty(L.N_OUT)

    def rhs(_t: float, y: np.ndarray, u: float) -> np.ndarray:
        dy = np.empty(L.N_STATE)
        bench_rhs(y, u, p, edges, dy, out)
        return dy

    y = y0.copy()
    pieces = [y[:, None]]
    for start, end, u in profile:
        inside = times[(times > start) & (times <= end)]
        sol = solve_ivp(rhs, (start, end), y, method="Radau", rtol=1e-8, atol=reference_atol(),
                        t_eval=inside, args=(u,))
        assert sol.success
        pieces.append(sol.y)
        y = sol.y[:, -1].copy()
    return np.concatenate(pieces, axis=1).T


@pytest.fixture(scope="module")
def study() -> dict[str, Any]:
    runs = {step: _fixed(step) for step in (2e-4, 5e-5)}
    times, _, plant = runs[2e-4]
    reference = radau_reference(plant, runs[2e-4][1][0], times, PROFILE)
    p = plant.params
    return {"times": times, "runs": runs, "reference": reference, "p_atm": p[L.P_ATM]}


@pytest.mark.parametrize("step", [2e-4, 5e-5])
def test_real_time_steps_agree_with_the_radau_reference(study: dict[str, Any],
                                                         step: float) -> None:
    ref = study["reference"]
    _, states, _ = study["runs"][step]
    assert np.max(np.abs(states[:, L.PB] - ref[:, L.PB])) < 1.0 * BAR
    assert np.max(np.abs(states[:, L.PA] - ref[:, L.PA])) < 0.01 * np.ptp(ref[:, L.PA])
    assert np.max(np.abs(states[:, L.X] - ref[:, L.X])) < 0.5e-3
    # the sinking speed's oscillation at rest is the reference's too: not numerical
    rest = study["times"] > 1.0
    assert np.ptp(ref[rest, L.V]) > 0.005
    assert np.ptp(states[rest, L.V]) == pytest.approx(np.ptp(ref[rest, L.V]), rel=0.1)


def test_the_load_sinks_steadily_without_oscillating() -> None:
    """At 0 V the pilot (p_b, vented) is gone: the valve set at 60 bar under a ~80 bar load
    pressure opens as a relief valve and the load sinks, p_b at tank. With viscous friction
    only it sinks at a steady speed, pA A_A = F + b v (force balance, v < 0); the
    oscillation of the speed in the study above comes from the Stribeck friction's falling
    branch (FS > FC below vs), a stick-slip of the rod seal, not from the valve."""
    times, states, plant = _fixed(2e-4, "viscous")
    rest = times > 1.0
    p_b = (states[rest, L.PB] - plant.params[L.P_ATM]) / BAR
    v = states[rest, L.V]
    assert np.ptp(p_b) < 1.0
    assert np.all(v < 0.0)                                   # sinking all the time
    assert np.std(v) < 0.02 * abs(np.mean(v))                # at a steady speed
    assert np.all(states[rest, L.XCA] > 0.0)                 # through the cracked valve
    p_a = states[rest, L.PA] - plant.params[L.P_ATM]
    balance = (10e3 + plant.params[L.VISCOUS] * v) / plant.params[L.AREA_A]
    assert p_a == pytest.approx(balance, rel=0.005)
    assert np.all(p_a > 60.0 * BAR)
