"""The 4/3 valve's centre types and the pressure-compensated (load-sensing) valve.

Flows are checked against the slides' orifice equation Q = K sqrt(dp) with K from the
datasheet (K10 = q_nom / sqrt(dp_nom), K0 from the leakage) and the underlap of chapter
Eq. 2.112 written out here; bench speeds against a root finder on the same equations.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrobench.config.bench import BENCH
from hydrobench.config.errors import ConfigError
from hydrobench.config.schema import validate
from hydrobench.model import layout as L
from hydrobench.model.params import edge_array
from hydrobench.model.valve import valve_flows
from hydrobench.simulation.plant import Plant

BAR = 1e5
DP0 = 1e4


def _k_values(valve: dict[str, Any]) -> tuple[float, float]:
    """(K10, K0 per edge) by hand: 40 l/min at 35 bar; 0.9 l/min total at 100 bar split over
    two paths of two edges each."""
    k10 = valve["nominal_flow"] / math.sqrt(valve["nominal_pressure_drop"])
    k0 = 0.5 * valve["leakage_flow"] / math.sqrt(0.5 * valve["leakage_pressure_drop"])
    return k10, k0


def _q(k: float, dp: float) -> float:
    return math.copysign(k * math.sqrt(abs(dp)), dp)


def _valve(bench: dict[str, Any], **changes: Any) -> dict[str, Any]:
    valve = copy.deepcopy(bench["valve"])
    valve.update(changes)
    return valve


@pytest.mark.parametrize("centre", ["closed", "float", "open", "tandem"])
def test_flows_at_centre(bench: dict[str, Any], centre: str) -> None:
    lap = 1.0
    valve = _valve(bench, centre=centre, centre_lap=lap)
    edges = edge_array(valve, 880.0)
    k10, k0 = _k_values(valve)
    under = k0 + (k10 - k0) * lap / 10.0           # an edge opened by the underlap (2.112)
    k_pa = k_pb = under if centre == "open" else k0
    k_at = k_bt = under if centre in ("float", "open") else k0
    ps, pa, pb, pt = 100 * BAR, 60 * BAR, 30 * BAR, 0.0
    qa, qb, qp, qt = valve_flows(0.0, ps, pa, pb, pt, edges, DP0, 0.0)
    q_pt = _q(k10 * lap / 10.0, ps - pt) if centre == "tandem" else 0.0
    assert qa == pytest.approx(_q(k_pa, ps - pa) - _q(k_at, pa - pt), rel=1e-6)
    assert qb == pytest.approx(_q(k_pb, ps - pb) - _q(k_bt, pb - pt), rel=1e-6)
    assert qp == pytest.approx(_q(k_pa, ps - pa) + _q(k_pb, ps - pb) + q_pt, rel=1e-6)
    assert qt == pytest.approx(_q(k_at, pa - pt) + _q(k_bt, pb - pt) + q_pt, rel=1e-6)


def test_centre_connections_close_beyond_the_lap(bench: dict[str, Any]) -> None:
    """At 5 V (beyond the 1 V lap) the centre connections are shut: a leak-free valve of
    any centre passes P->A as the closed one; the float centre's B->T edge meters with
    its opening advanced by the lap (Eq. 2.112)."""
    ps, pa, pb = 100 * BAR, 60 * BAR, 30 * BAR
    tight = {"leakage_flow": 0.0}
    closed = valve_flows(5.0, ps, pa, pb, 0.0, edge_array(_valve(bench, **tight), 880.0),
                         DP0, 0.0)
    k10, _ = _k_values(bench["valve"])
    assert closed[0] == pytest.approx(_q(0.5 * k10, ps - pa), rel=1e-9)
    for centre in ("float", "tandem"):
        edges = edge_array(_valve(bench, centre=centre, centre_lap=1.0, **tight), 880.0)
        flows = valve_flows(5.0, ps, pa, pb, 0.0, edges, DP0, 0.0)
        assert flows[0] == pytest.approx(closed[0], rel=1e-9)
        assert flows[2] == pytest.approx(closed[2], rel=1e-9)
    edges = edge_array(_valve(bench, centre="float", centre_lap=1.0, **tight), 880.0)
    assert valve_flows(5.0, ps, pa, pb, 0.0, edges, DP0, 0.0)[1] == pytest.approx(
        -_q(0.6 * k10, pb), rel=1e-9)


def test_float_centre_vents_both_chambers_at_rest(bench: dict[str, Any]) -> None:
    """A float-centre valve at 0 V lets both chambers fall to tank (the real crane's valve:
    p_b ~ 0 bar at rest), where the closed centre holds them near half supply: only the
    P->A leak K0 against the open A->T edge remains, pA = ps K0^2 / (K0^2 + K_AT^2)."""
    bench["cylinder"].update(initial_pressure_a=50 * BAR, initial_pressure_b=50 * BAR)
    bench["valve"].update(centre="float", centre_lap=1.0)
    plant = Plant(bench)
    plant.advance(0.5, 0.0)
    p_tank = plant.params[L.P_TANK]
    k10, k0 = _k_values(bench["valve"])
    k_at = k0 + (k10 - k0) * 0.1
    rest = bench["supply"]["pressure"] * k0 ** 2 / (k0 ** 2 + k_at ** 2)
    assert rest < 1 * BAR
    assert plant.state[L.PA] - p_tank == pytest.approx(rest, rel=0.02)
    assert plant.state[L.PB] - p_tank == pytest.approx(rest, rel=0.02)


def test_compensator_sets_the_flow_while_the_margin_allows(bench: dict[str, Any]) -> None:
    dp_c = 10 * BAR
    edges = edge_array(bench["valve"], 880.0)
    k10, k0 = _k_values(bench["valve"])
    k = k0 + (k10 - k0) * 0.5
    ps = 100 * BAR
    for pa in (10 * BAR, 50 * BAR, 85 * BAR, 95 * BAR, 99 * BAR):
        qa = valve_flows(5.0, ps, pa, 0.0, 0.0, edges, DP0, dp_c)[0]
        expected = _q(k, min(ps - pa, dp_c)) - _q(k0 * 0.5, pa)
        assert qa == pytest.approx(expected, rel=1e-6)
    # without the compensator the same edge passes the full orifice flow
    assert valve_flows(5.0, ps, 10 * BAR, 0.0, 0.0, edges, DP0, 0.0)[0] > 2.9 * _q(k, dp_c)


@pytest.mark.parametrize("load", [1e3, 8e3, 11.5e3])
def test_compensated_extension_speed_is_load_independent_until_the_margin(
        bench: dict[str, Any], load: float) -> None:
    """At 5 V the piston extends at v = K(5 V) sqrt(dp_c) / A_A whatever the load, as long
    as ps - pA >= dp_c; the 11.5 kN load leaves less margin and the edge meters as an
    orifice: v from the root finder on pA A_A - pB A_B = F + b v."""
    dp_c = 10 * BAR
    bench["valve"].update(compensator_pressure_drop=dp_c, leakage_flow=0.0)
    bench["supply"]["pressure"] = 100 * BAR
    bench["friction"].update(static_force=0.0, coulomb_force=0.0, viscous=2000.0)
    bench["cylinder"].update(load_force=load, initial_position=0.02)
    plant = Plant(bench)
    plant.advance(0.3, 5.0)
    p = plant.params
    k10, _ = _k_values(bench["valve"])
    k = 0.5 * k10
    a_a, a_b, b, ps = p[L.AREA_A], p[L.AREA_B], 2000.0, 100 * BAR

    def balance(v: float) -> float:
        p_a = ps - (a_a * v / k) ** 2
        p_b = (a_b * v / k) ** 2
        return p_a * a_a - p_b * a_b - load - b * v

    compensated = k * math.sqrt(dp_c) / a_a
    p_a_needed = (load + b * compensated + (a_b * compensated / k) ** 2 * a_b) / a_a
    if ps - p_a_needed >= dp_c:
        expected = compensated
    else:
        expected = brentq(balance, 1e-6, compensated)
    assert plant.state[L.V] == pytest.approx(expected, rel=0.01)
    assert (load == 11.5e3) == (ps - p_a_needed < dp_c)


def test_bad_centre_is_reported() -> None:
    with pytest.raises(ConfigError) as info:
        validate({"valve": {"centre": "h-spool"}}, BENCH, "bench.yaml")
    assert "valve.centre" in str(info.value) and "float" in str(info.value)
    cfg = validate({"valve": {"centre": "float", "centre_lap": "0.5 V",
                              "compensator_pressure_drop": "12 bar"}}, BENCH, "bench.yaml")
    assert cfg["valve"]["compensator_pressure_drop"] == pytest.approx(12e5)
    assert np.isclose(cfg["valve"]["centre_lap"], 0.5)
