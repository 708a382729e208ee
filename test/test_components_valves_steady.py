"""Each valve model's steady state against a root finder on its force balance and orifices.

The expected values come from the chapter's force balances and orifice equations written
out here again, independently of the component kernels (the two-way flow control valve
keeps its intermediate pressure p1 as an unknown instead of the chapter's elimination),
solved with scipy's root finders. The models are integrated to rest offline.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from hydrobench.circuits import (
    counterbalance,
    directional_valve,
    flow_control_2way,
    flow_control_3way,
    pressure_reducing,
    relief_valve,
    restriction,
    semi_empirical_relief,
)
from hydrobench.circuits.base import input_table
from hydrobench.config.components import shipped

LPM = 1e-3 / 60.0
BAR = 1e5
REL = 0.01  # the requirement: within 1 %


def _orifice(cd: float, area: float, dp: float, rho: float) -> float:
    return cd * area * math.copysign(math.sqrt(2.0 * abs(dp) / rho), dp)


def _rest(circuit, duration: float = 1.0) -> np.ndarray:  # noqa: ANN001
    """The state after ``duration`` s (the inputs are constant)."""
    return circuit.offline(duration, 2).y[-1]


def _solve(equations, guess):  # noqa: ANN001, ANN202
    solution, info, ier, msg = fsolve(equations, guess, full_output=True, xtol=1e-13)
    assert ier == 1, msg
    return solution


@pytest.mark.parametrize("flow_lpm", [10.0, 30.0])
def test_spool_relief_valve(flow_lpm: float) -> None:
    values = shipped(relief_valve.FILES[relief_valve.SPOOL])
    v = values["valve"]
    d, cd, th, kj, rho = (v["spool_diameter"], v["discharge_coefficient"], v["jet_angle"],
                          v["spring_rate"], v["density"])
    area = math.pi * d * d / 4
    x0 = v["setting"] * area / kj
    q = flow_lpm * LPM

    def opening(p1: float) -> float:  # force balance Eq. 2.62-2.65 at rest, linear in x
        return (p1 * area - kj * x0) / (kj + 2 * cd * math.pi * d * math.cos(th) * p1)

    p1 = brentq(lambda p: _orifice(cd, math.pi * d * opening(p), p, rho) - q,
                v["setting"] * 1.000001, 2 * v["setting"])
    circuit = relief_valve.build(relief_valve.SPOOL, values,
                                 input_table([(0.0, [q]), (1.0, [q])]))
    state = _rest(circuit)
    assert state[0] == pytest.approx(p1, rel=REL / 10)
    assert state[1] == pytest.approx(opening(p1), rel=REL)


@pytest.mark.parametrize("flange", [0.0, 0.6])
def test_poppet_relief_valve(flange: float) -> None:
    values = shipped(relief_valve.FILES[relief_valve.POPPET])
    values["valve"]["flange_factor"] = flange
    v = values["valve"]
    d, a, cd, km, rho = (v["seat_diameter"], v["half_angle"], v["discharge_coefficient"],
                         v["spring_rate"], v["density"])
    x0 = v["setting"] * math.pi * d * d / 4 / km
    q = 25 * LPM

    def area(x: float) -> float:  # Eq. 2.31
        return math.pi * x * math.sin(a) * (d - x * math.sin(a) * math.cos(a))

    def equations(z: np.ndarray) -> list[float]:
        p1, x = z[0] * BAR, z[1] * 1e-3
        reaction = 2 * cd * area(x) * math.cos(a) * p1          # Eq. 2.54 with Eq. 2.31
        force = (p1 * (math.pi * d * d / 4 - math.pi * d * x * math.sin(a) * math.cos(a))
                 - (1 - flange) * reaction - km * (x + x0))     # Eq. 2.55-2.59
        return [force / 100.0, (_orifice(cd, area(x), p1, rho) - q) / LPM]

    p1, x = _solve(equations, [110.0, 0.4])
    circuit = relief_valve.build(relief_valve.POPPET, values,
                                 input_table([(0.0, [q]), (1.0, [q])]))
    state = _rest(circuit, 2.0)
    assert state[0] == pytest.approx(p1 * BAR, rel=REL / 10)
    assert state[1] == pytest.approx(x * 1e-3, rel=REL)


@pytest.mark.parametrize("consumer", [False, True])
def test_pressure_reducing_valve(consumer: bool) -> None:
    values = shipped("pressure_reducing_valve")
    v, rig = values["valve"], values["test_circuit"]
    d, cd, th, kj, rho = (v["spool_diameter"], v["discharge_coefficient"], v["jet_angle"],
                          v["spring_rate"], v["density"])
    area = math.pi * d * d / 4
    x0 = v["setting"] * area / kj
    p1 = rig["supply_pressure"]
    k_out = rig["load_k1"] + (rig["consumer_k2"] if consumer else 0.0)

    def equations(z: np.ndarray) -> list[float]:
        p2, x = z[0] * BAR, z[1] * 1e-3
        force = (kj * (x0 - x) - 2 * cd * math.pi * d * x * math.cos(th) * (p1 - p2)
                 - p2 * area)                                    # Eq. 2.77-2.80
        flow = _orifice(cd, math.pi * d * x, p1 - p2, rho) - k_out * math.sqrt(p2)  # 2.75-2.81
        return [force / 10.0, flow / LPM]

    p2, x = _solve(equations, [38.0, 0.1])
    k2 = rig["consumer_k2"] if consumer else 0.0
    circuit = pressure_reducing.build(values, input_table([(0.0, [p1, k2]), (1.0, [p1, k2])]))
    state = _rest(circuit)
    assert state[0] == pytest.approx(p2 * BAR, rel=REL / 10)
    assert state[1] == pytest.approx(x * 1e-3, rel=REL)


@pytest.mark.parametrize(("throttle_mm2", "k1_lpm"), [(4.0, 0.75), (8.0, 2.0)])
def test_two_way_flow_control_valve_with_its_intermediate_volume(throttle_mm2: float,
                                                                 k1_lpm: float) -> None:
    values = shipped("flow_control_valve_2way")
    v, rig = values["valve"], values["test_circuit"]
    d, cd, th, kj, rho = (v["compensator_diameter"], v["discharge_coefficient"],
                          v["jet_angle"], v["spring_rate"], v["density"])
    area = math.pi * d * d / 4
    x0 = v["setting"] * area / kj
    ps, at = rig["supply_pressure"], throttle_mm2 * 1e-6
    k1 = k1_lpm * LPM / math.sqrt(BAR)

    def equations(z: np.ndarray) -> list[float]:
        p1, p2, x = z[0] * BAR, z[1] * BAR, z[2] * 1e-3
        q_comp = _orifice(cd, math.pi * d * x, ps - p1, rho)    # Eq. 2.93, compensator edge
        q_throttle = _orifice(cd, at, p1 - p2, rho)             # Eq. 2.93, main throttle
        q_load = k1 * math.sqrt(max(p2, 0.0))                   # Eq. 2.76
        force = (kj * (x0 - x) - 2 * cd * math.pi * d * x * math.cos(th) * (ps - p1)
                 - (p1 - p2) * area)                             # Eq. 2.88-2.92 at rest
        return [(q_comp - q_throttle) / LPM, (q_throttle - q_load) / LPM, force]

    q_guess = cd * at * math.sqrt(2 * v["setting"] / rho)
    p2_guess = (q_guess / k1) ** 2 / BAR
    p1, p2, x = _solve(equations, [p2_guess + 8.0, p2_guess, 0.1])
    circuit = flow_control_2way.build(values, input_table([(0.0, [k1, 0.0]), (1.0, [k1, 0.0])]),
                                      throttle=at)
    out = circuit.offline(1.0, 2)
    assert out["p2"][-1] == pytest.approx(p2 * BAR, rel=REL / 10)
    assert out["x"][-1] == pytest.approx(x * 1e-3, rel=REL)
    assert out["p1"][-1] == pytest.approx(p1 * BAR, rel=REL / 10)  # the eliminated volume
    assert out["q1"][-1] == pytest.approx(_orifice(cd, at, (p1 - p2) * BAR, rho), rel=REL / 10)


def test_three_way_flow_control_valve() -> None:
    values = shipped("flow_control_valve_3way")
    v, rig = values["valve"], values["test_circuit"]
    d, cd, th, kj, rho = (v["compensator_diameter"], v["discharge_coefficient"],
                          v["jet_angle"], v["spring_rate"], v["density"])
    area = math.pi * d * d / 4
    x0 = v["setting"] * area / kj
    qp, at = rig["pump_flow"], v["throttle_area"]
    k1 = 1.5 * LPM / math.sqrt(BAR)

    def equations(z: np.ndarray) -> list[float]:
        p1, p2, x = z[0] * BAR, z[1] * BAR, z[2] * 1e-3
        q1 = _orifice(cd, at, p1 - p2, rho)                      # Eq. 2.102
        qt = _orifice(cd, math.pi * d * x, p1, rho)              # Eq. 2.103
        force = ((p1 - p2) * area - kj * (x0 + x)
                 - 2 * cd * math.pi * d * x * math.cos(th) * p1)  # Eq. 2.101 at rest
        return [(qp - q1 - qt) / LPM, (q1 - k1 * math.sqrt(max(p2, 0.0))) / LPM, force]

    p1, p2, x = _solve(equations, [70.0, 58.0, 0.3])
    circuit = flow_control_3way.build(values, input_table([(0.0, [k1, 0.0]), (1.0, [k1, 0.0])]))
    state = _rest(circuit)
    assert state[0] == pytest.approx(p1 * BAR, rel=REL / 10)
    assert state[1] == pytest.approx(p2 * BAR, rel=REL / 10)
    assert state[2] == pytest.approx(x * 1e-3, rel=REL)


def _cbv_force(v: dict, x: float, p1: float, p2: float, p3: float) -> float:
    """Eq. 2.105 at rest, written out: load annulus, pilot piston, ring, flow force, spring."""
    d, big, a, cd, kj = (v["seat_diameter"], v["poppet_diameter"], v["half_angle"],
                         v["discharge_coefficient"], v["spring_rate"])
    a1 = math.pi * (big * big - d * d) / 4
    a3 = v["pilot_ratio"] * a1
    x0 = v["setting"] * a1 / kj
    ring = math.pi * d * x * math.sin(a) * math.cos(a)
    flow_area = math.pi * x * math.sin(a) * (d - x * math.sin(a) * math.cos(a))
    return ((p1 - p2) * (a1 + ring) + (p3 - p2) * a3
            + 2 * cd * flow_area * math.cos(a) * (p1 - p2) - kj * (x0 + x))


def test_counterbalance_valve_opening_against_pilot_pressure() -> None:
    values = shipped("counterbalance_valve")
    v, rig = values["valve"], values["test_circuit"]
    p1, p2, p3 = rig["held_load_pressure"], rig["held_back_pressure"], 14 * BAR
    x = brentq(lambda x: _cbv_force(v, x, p1, p2, p3), 1e-9, v["max_opening"])
    circuit = counterbalance.build(counterbalance.HELD, values,
                                   input_table([(0.0, [p3]), (1.0, [p3])]))
    assert _rest(circuit)[0] == pytest.approx(x, rel=REL)
    # and it holds: below the cracking pilot pressure the poppet stays shut
    crack = p2 + (v["setting"] - (p1 - p2)) / v["pilot_ratio"]  # (p1-p2) A1 + (p3-p2) A3 = kj x0
    shut = counterbalance.build(counterbalance.HELD, values,
                                input_table([(0.0, [0.95 * crack]), (1.0, [0.95 * crack])]))
    assert _rest(shut)[0] == 0.0


def test_counterbalance_valve_lowering_speed() -> None:
    values = shipped("counterbalance_valve")
    v, rig = values["valve"], values["test_circuit"]
    area = math.pi * rig["bore"] ** 2 / 4
    weight = rig["mass"] * counterbalance.GRAVITY
    p3 = rig["lowering_pilot"]
    d, a, cd, rho = v["seat_diameter"], v["half_angle"], v["discharge_coefficient"], v["density"]

    def equations(z: np.ndarray) -> list[float]:
        p1, x, speed = z[0] * BAR, z[1] * 1e-3, z[2]       # speed > 0 lowering
        flow_area = math.pi * x * math.sin(a) * (d - x * math.sin(a) * math.cos(a))
        return [(p1 * area - weight + rig["viscous"] * speed) / 100.0,   # piston at rest
                (_orifice(cd, flow_area, p1, rho) - area * speed) / LPM,  # oil out = Q1
                _cbv_force(v, x, p1, 0.0, p3)]

    p1, x, speed = _solve(equations, [90.0, 0.1, 0.06])
    result = counterbalance.load_holding(shipped("counterbalance_valve"))
    window = (result.t > rig["hold_until"] + rig["pilot_rise"] + 0.6) & (
        result.t < rig["lower_until"])
    assert -result["v"][window].mean() == pytest.approx(speed, rel=REL)
    assert result["p1"][window].mean() == pytest.approx(p1 * BAR, rel=REL / 10)
    # load holding: no motion before the pilot rises, nor after it is removed
    held = result.t < rig["hold_until"]
    assert np.all(result["v"][held] == 0.0)
    assert np.ptp(result["z"][result.t > rig["lower_until"] + rig["pilot_rise"] + 0.5]) < 1e-4


def _triangular(v: dict, edge: str, opening: float) -> float:
    e = v[f"edge_{edge}"]
    o = opening - e.get("overlap", 0.0)
    return e["grooves"] * math.tan(e["angle"]) * o * o if o > 0 else 0.0   # Eq. 2.33


@pytest.mark.parametrize("variant", [directional_valve.SOLENOID, directional_valve.FIRST_ORDER])
def test_solenoid_valve_position_and_port_pressures(variant: int) -> None:
    values = shipped(directional_valve.FILES[directional_valve.SOLENOID])
    sol, v, rig = values["solenoid"], values["valve"], values["test_circuit"]
    u = 8.0
    x = sol["force_constant"] * u / (sol["resistance"] * sol["spring_rate"])  # Eq. 2.113-2.117
    ps, kl, rho, cd = rig["supply_pressure"], rig["load_k"], v["density"], 0.61

    def equations(z: np.ndarray) -> list[float]:
        pa, pb = z * BAR
        q_pa = _orifice(cd, _triangular(v, "PA", x), ps - pa, rho)
        q_bt = _orifice(cd, _triangular(v, "BT", x), pb, rho)
        q_load = kl * math.sqrt(pa - pb)
        return [(q_pa - q_load) / LPM, (q_load - q_bt) / LPM]

    pa, pb = _solve(equations, [75.0, 25.0])
    circuit = directional_valve.build(variant, values, input_table([(0.0, [u]), (1.0, [u])]))
    state = _rest(circuit, 0.5)
    assert state[1] == pytest.approx(x, rel=REL / 10)
    assert state[4] == pytest.approx(pa * BAR, rel=REL / 10)
    assert state[5] == pytest.approx(pb * BAR, rel=REL / 10)


def test_cv_valve_port_pressures() -> None:
    values = shipped(directional_valve.FILES[directional_valve.CV])
    v, rig = values["valve"], values["test_circuit"]
    cv = v["nominal_flow"] / (v["nominal_voltage"] * math.sqrt(v["nominal_pressure_drop"]))
    assert cv == pytest.approx(2.138e-8, rel=1e-3)                    # the chapter's example
    u, ps, kl = 6.0, rig["supply_pressure"], rig["load_k"]

    def equations(z: np.ndarray) -> list[float]:                      # Eq. 2.129, U > 0
        pa, pb = z * BAR
        q_load = kl * math.sqrt(pa - pb)
        return [(cv * u * math.sqrt(ps - pa) - q_load) / LPM,
                (q_load - cv * u * math.sqrt(pb)) / LPM]

    pa, pb = _solve(equations, [70.0, 30.0])
    state = _rest(directional_valve.build(directional_valve.CV, values,
                                          input_table([(0.0, [u]), (1.0, [u])])), 0.2)
    assert state[3] == pytest.approx(u, rel=1e-6)
    assert state[4] == pytest.approx(pa * BAR, rel=REL / 10)
    assert state[5] == pytest.approx(pb * BAR, rel=REL / 10)


def test_semi_empirical_relief_valve() -> None:
    values = semi_empirical_relief.with_static(shipped("semi_empirical_relief"))
    v = values["valve"]
    pref, c1, c2 = v["reference_pressure"], v["c1"], v["c2"]
    q = 30 * LPM
    p1 = brentq(lambda p: (p - pref) / (c1 / math.sqrt(p) + c2 * math.sqrt(p)) - q,
                pref * 1.0001, 130 * BAR)                              # Eq. 2.135
    circuit = semi_empirical_relief.build(values, input_table([(0.0, [q]), (1.0, [q])]),
                                          y0=np.zeros(2))
    state = _rest(circuit)
    assert state[0] == pytest.approx(p1, rel=REL / 10)
    assert state[1] == pytest.approx(q / math.sqrt(p1), rel=REL / 10)


def test_table_restriction_inverse() -> None:
    values = shipped("restriction_table")
    table = values["restriction"]["flow_table"]
    q = 25 * LPM
    # between the points (1.5 bar, 20 l/min) and (3 bar, 30 l/min), linear in sqrt(dp)
    (dp_a, q_a), (dp_b, q_b) = table[1], table[2]
    s = math.sqrt(dp_a) + (q - q_a) / (q_b - q_a) * (math.sqrt(dp_b) - math.sqrt(dp_a))
    state = _rest(restriction.build(restriction.TABLE, values,
                                    input_table([(0.0, [q, 0.5]), (1.0, [q, 0.5])])), 0.5)
    assert state[0] == pytest.approx(s * s, rel=1e-4)
    # Kv table at 50 %: 1.2 m^3/h of water at 1 bar, Q = Kv/3600 sqrt(1000/rho dp/1 bar)
    kv = 1.2 / 3600
    dp = (q / kv) ** 2 * values["restriction"]["density"] / 1000 * BAR
    state = _rest(restriction.build(restriction.KV, values,
                                    input_table([(0.0, [q, 0.5]), (1.0, [q, 0.5])])), 0.5)
    assert state[0] == pytest.approx(dp, rel=1e-4)
