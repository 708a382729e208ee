"""The compensated valve's compensator spools and the counterbalance pilot's damping orifice.

The compensator's steady flow is checked against a root finder on the chapter's
equations (Eq. 2.93, 2.95, 2.98) written out here; the pilot volume's filling through
its orifice against the closed-form solution of Eq. 2.13 into Eq. 2.23; the quiet
compensated lowering by the step-size study of docs/stability.md.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from test_counterbalance_rest import radau_reference

from hydrobench.config.bench import placed_values
from hydrobench.config.scenario import load_scenario
from hydrobench.model import layout as L
from hydrobench.model.bench import pilot
from hydrobench.model.compensator import compensated_flows
from hydrobench.model.params import edge_array, pack
from hydrobench.simulation.plant import Plant

REPO = Path(__file__).resolve().parents[1]
CRANE = REPO / "config" / "scenarios" / "crane_lowering.yaml"
BAR = 1e5
D, CD, THETA, KJ, DP_SET, X_MAX, RHO = 8e-3, 0.61, math.radians(69), 5e3, 10 * BAR, 2e-3, 880.0
"""config/components/valve_compensator.yaml, by hand in SI."""


def _crane(pilot_orifice: float | None) -> dict[str, Any]:
    bench = copy.deepcopy(load_scenario(CRANE).bench)
    bench["valve"]["compensator"] = {"parameters": "valve_compensator"}
    counterbalance = bench["lines"]["a"]["counterbalance"]
    counterbalance.pop("pilot_orifice", None)
    if pilot_orifice is not None:
        counterbalance.update(pilot_orifice=pilot_orifice, pilot_volume=5e-6)
    return bench


def _steady_opening(u: float, ps: float, pa: float, block: np.ndarray,
                    edges: np.ndarray) -> tuple[float, float]:
    """(x m, qA m^3/s) after marching the P->A compensator to rest with scipy."""
    def rate(_t: float, z: np.ndarray) -> list[float]:
        return [compensated_flows(u, ps, pa, 0.0, 0.0, edges, 1e4, z[0], X_MAX, block)[4]]

    sol = solve_ivp(rate, (0.0, 2.0), [X_MAX], method="LSODA", rtol=1e-10, atol=1e-12)
    x = float(sol.y[0, -1])
    return x, compensated_flows(u, ps, pa, 0.0, 0.0, edges, 1e4, x, X_MAX, block)[0]


def test_compensated_flow_at_rest_is_the_root_of_the_force_balance(bench: dict[str, Any]
                                                                   ) -> None:
    cfg = copy.deepcopy(bench)
    cfg["valve"]["compensator"] = {"parameters": "valve_compensator"}
    packed = pack(cfg, placed_values(cfg))
    block = packed.params[L.VALVE_COMP_BLOCK:L.VALVE_COMP_BLOCK + L.VALVE_COMP_SIZE]
    edges = edge_array(cfg["valve"], RHO)
    valve = cfg["valve"]
    k10 = valve["nominal_flow"] / math.sqrt(valve["nominal_pressure_drop"])
    k0 = 0.5 * valve["leakage_flow"] / math.sqrt(0.5 * valve["leakage_pressure_drop"])
    u = 4.0
    kt = k0 + (k10 - k0) * u / 10.0                  # the slides' 3-point table at 4 V
    k_at = k0 * (1.0 - u / 10.0)                     # A->T closing: its leakage, tank at 0
    area = math.pi * D * D / 4.0
    x0 = DP_SET * area / KJ
    root = math.sqrt(2.0 / RHO)

    def by_hand(x: float, ps: float, p2: float) -> tuple[float, float]:
        kx = CD * math.pi * D * x * root                                    # Eq. 2.93
        p1 = (kx * kx * ps + kt * kt * p2) / (kx * kx + kt * kt)            # Eq. 2.95
        force = KJ * (x0 - x) - 2 * CD * math.pi * D * x * math.cos(THETA) * (ps - p1) \
            - area * (p1 - p2)                                              # Eq. 2.98
        return force, kt * math.sqrt(p1 - p2)

    flows = []
    for ps, pa in ((150 * BAR, 60 * BAR), (150 * BAR, 120 * BAR)):
        x_expected = brentq(lambda x, ps=ps, pa=pa: by_hand(x, ps, pa)[0], 1e-9, X_MAX,
                            xtol=1e-14)
        x, q = _steady_opening(u, ps, pa, block, edges)
        assert x == pytest.approx(x_expected, rel=1e-4)
        assert q + k_at * math.sqrt(pa) == pytest.approx(by_hand(x_expected, ps, pa)[1],
                                                         rel=1e-4)
        flows.append(q + k_at * math.sqrt(pa))
    # compensated: the flow hardly depends on the load, K(U) sqrt(dp) with dp a little below
    # dp_set (the spring's and the flow force's share, kj x + Fr over pi D^2/4)
    assert flows[1] == pytest.approx(flows[0], rel=0.04)   # a plain edge: x sqrt(3)
    assert kt * math.sqrt(0.8 * DP_SET) < flows[0] < kt * math.sqrt(DP_SET)
    # below the margin the compensator is wide open: two orifices in series (Eq. 2.96)
    ps, pa = 150 * BAR, 145 * BAR
    x, q = _steady_opening(u, ps, pa, block, edges)
    assert x == pytest.approx(X_MAX)
    kx = CD * math.pi * D * X_MAX * root
    assert q + k_at * math.sqrt(pa) == pytest.approx(
        kx * kt / math.sqrt(kx * kx + kt * kt) * math.sqrt(ps - pa), rel=1e-6)


def test_the_pilot_volume_fills_through_its_orifice_as_the_closed_form_says() -> None:
    """V/Be dp/dt = K sqrt(ps - p) gives sqrt(ps - p) = sqrt(ps - p0) - Be K t / (2 V)."""
    k, volume, beta, ps, p0 = 2e-9, 5e-6, 1e9, 80 * BAR, 1 * BAR

    def rate(_t: float, z: np.ndarray) -> list[float]:
        return [pilot(z[0], ps, k, volume, beta, 1e4, 0.0)[2]]

    filled = 2 * volume * math.sqrt(ps - p0) / (beta * k)              # time to fill
    times = np.linspace(0.0, 0.9 * filled, 10)
    sol = solve_ivp(rate, (0.0, times[-1]), [p0], t_eval=times, rtol=1e-10, atol=1.0)
    expected = ps - (math.sqrt(ps - p0) - beta * k * times / (2 * volume)) ** 2
    np.testing.assert_allclose(sol.y[0], expected, rtol=1e-6)
    assert pilot(p0, ps, k, volume, beta, 1e4, 0.0)[1] == pytest.approx(k * math.sqrt(ps - p0))
    assert pilot(p0, ps, 0.0, volume, beta, 1e4, 0.0)[:2] == (ps, 0.0)


T_END = 1.8
PROFILE = ((0.0, 1.0, 0.0), (1.0, T_END, -2.0))
"""crane_lowering.yaml's command up to the end of the lowering."""


def _lowering(bench: dict[str, Any], step: float) -> tuple[np.ndarray, np.ndarray, Plant]:
    bench = copy.deepcopy(bench)
    bench["solver"].update(method="fixed", step=step)
    plant = Plant(bench)
    times = np.arange(1, int(round(T_END * 1000)) + 1) * 1e-3
    rows = [plant.state.copy()]
    for t in times:
        plant.advance(t, -2.0 if t > 1.0 else 0.0)
        rows.append(plant.state.copy())
    return np.concatenate(([0.0], times)), np.array(rows), plant


@pytest.mark.slow
def test_compensated_lowering_is_quiet_with_a_damped_pilot() -> None:
    """docs/stability.md: the dynamic compensator alone still swings (a compensated valve
    feeds the pilot line as a flow source); a 0.05 mm pilot orifice into 5 cm^3 makes the
    lowering quiet, at both real-time steps and in the Radau reference alike."""
    late = None
    swings = {}
    for orifice in (None, 0.05e-3):
        for step in (2e-4, 5e-5):
            times, states, plant = _lowering(_crane(orifice), step)
            late = (times > 1.55) & (times <= T_END)
            swings[orifice, step] = np.ptp(states[late, L.PA]) / BAR
        if orifice is not None:
            ref = radau_reference(plant, states[0], times, PROFILE)
            swings[orifice, "radau"] = np.ptp(ref[late, L.PA]) / BAR
            assert np.max(np.abs(states[:, L.PA] - ref[:, L.PA])) < 1.0 * BAR
    assert swings[None, 2e-4] > 50.0
    assert swings[None, 5e-5] == pytest.approx(swings[None, 2e-4], rel=0.1)
    for key in ((0.05e-3, 2e-4), (0.05e-3, 5e-5), (0.05e-3, "radau")):
        assert swings[key] < 5.0, key
