"""Each component against its own equations, solved by hand or by a root finder here."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from hydrobench.model import layout as L
from hydrobench.simulation.plant import Plant
from hydrobench.solver import SolverError

P_ATM = 101325.0
K10 = (40 / 60000) / math.sqrt(35e5)
K0 = (0.45 / 60000) / math.sqrt(50e5)


def _k(u: float, opens_positive: bool, lap: float = 0.0) -> float:
    """The slides' 3-point K table, shifted by the lap (Eq. 2.111-2.112)."""
    s = (u - lap) if opens_positive else (-u - lap)
    s = min(max(s, -10.0), 10.0)
    return K0 * (1 + s / 10) if s < 0 else K0 + (K10 - K0) * s / 10


def _q(k: float, dp: float) -> float:
    return k * math.copysign(math.sqrt(abs(dp)), dp)


def _valve_test(bench: dict, p_a: float = 50e5, p_b: float = 50e5) -> Plant:
    return Plant(bench, drive=L.DRIVE_PORTS_HELD, held_pressures=(p_a, p_b))


def _advance(plant: Plant, until: float, command: float, tick: float = 1e-3) -> None:
    while plant.time < until - 1e-12:
        plant.advance(min(plant.time + tick, until), command)


def test_spool_first_order_step_and_exact_event_landing(bench: dict) -> None:
    """Eq. 2.127: U = U_in (1 - exp(-t/tau)); a step at 0.2345 s, inside a 1 ms tick."""
    plant = _valve_test(bench)
    tau = bench["valve"]["tau"]
    _advance(plant, 0.2345, 0.0)
    assert plant.time == pytest.approx(0.2345, abs=1e-15)
    for t in (0.235, 0.236, 0.2345 + tau, 0.25):
        _advance(plant, t, -2.0)
        expected = -2.0 * (1 - math.exp(-(t - 0.2345) / tau))
        assert plant.state[L.U] == pytest.approx(expected, rel=1e-5)


def test_rodas3_is_third_order(bench: dict) -> None:
    """Halving the step divides the spool error by about 2^3 (the method's order)."""
    tau = bench["valve"]["tau"]
    errors = []
    for step in (1e-3, 5e-4):
        bench["solver"]["step"] = step
        plant = _valve_test(bench)
        plant.advance(0.004, 5.0)
        errors.append(abs(plant.state[L.U] - 5.0 * (1 - math.exp(-0.004 / tau))))
    assert 6.0 < errors[0] / errors[1] < 10.0


def test_spool_second_order_step(bench: dict) -> None:
    bench["valve"].update(dynamics="second_order", natural_frequency=60.0, damping=0.5)
    plant = _valve_test(bench)
    w, z = 2 * math.pi * 60.0, 0.5
    wd = w * math.sqrt(1 - z * z)
    for t in (0.002, 0.005, 0.01, 0.02):
        _advance(plant, t, 4.0)
        expected = 4.0 * (1 - math.exp(-z * w * t) * (math.cos(wd * t)
                                                      + z / math.sqrt(1 - z * z)
                                                      * math.sin(wd * t)))
        assert plant.state[L.U] == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("lap", [0.0, 1.0, -0.5])
def test_valve_port_flows_follow_the_edge_table(bench: dict, lap: float) -> None:
    """qA = qPA - qAT, qB = qPB - qBT, qP = qPA + qPB, qT = qAT + qBT with K(U)."""
    bench["valve"]["overlap"] = lap
    plant = _valve_test(bench, 30e5, 60e5)
    p_s, p_a, p_b, p_t = P_ATM + 100e5, P_ATM + 30e5, P_ATM + 60e5, P_ATM
    for u in (-10.0, -4.0, -0.7, 0.0, 0.5, 2.0, 10.0):
        plant.integrator.state[L.U] = u
        plant.integrator.evaluate(u)
        s = plant.sample()
        q_pa, q_pb = _q(_k(u, True, lap), p_s - p_a), _q(_k(u, False, lap), p_s - p_b)
        q_at, q_bt = _q(_k(u, False, lap), p_a - p_t), _q(_k(u, True, lap), p_b - p_t)
        assert s.q_a == pytest.approx(q_pa - q_at, rel=1e-9, abs=1e-15)
        assert s.q_b == pytest.approx(q_pb - q_bt, rel=1e-9, abs=1e-15)
        assert s.q_supply == pytest.approx(q_pa + q_pb, rel=1e-9)
        assert s.q_tank == pytest.approx(q_at + q_bt, rel=1e-9)
    if lap > 0:
        plant.integrator.state[L.U] = 0.9 * lap
        plant.integrator.evaluate(0.9 * lap)
        leak_only = plant.sample().q_supply
        assert leak_only < 2 * K0 * math.sqrt(100e5), "inside the overlap only leakage flows"


def test_stribeck_curve_of_the_friction_test(bench: dict) -> None:
    plant = Plant(bench, drive=L.DRIVE_VELOCITY, held_pressures=(0.0, 0.0))
    fr = bench["friction"]
    for v in (-0.2, -0.02, -0.003, 0.0, 0.0005, 0.01, 0.05, 0.2):
        plant.advance(plant.time + 1e-3, v)
        level = fr["coulomb_force"] + (fr["static_force"] - fr["coulomb_force"]) * math.exp(
            -(v / fr["stribeck_velocity"]) ** 2)
        expected = level * math.tanh(v / fr["sign_velocity"]) + fr["viscous"] * v
        assert plant.sample().friction == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_lugre_slides_at_the_stribeck_level(bench: dict) -> None:
    """At constant speed the bristles settle at z = g(v)/sigma0, so F = g(v) + b v."""
    bench["friction"]["model"] = "lugre"
    fr = bench["friction"]
    for v in (0.005, 0.05, -0.1):
        plant = Plant(copy.deepcopy(bench), drive=L.DRIVE_VELOCITY, held_pressures=(0.0, 0.0))
        _advance(plant, 3.0, v)
        g = fr["coulomb_force"] + (fr["static_force"] - fr["coulomb_force"]) * math.exp(
            -(v / fr["stribeck_velocity"]) ** 2)
        assert plant.sample().friction == pytest.approx(math.copysign(g, v) + fr["viscous"] * v,
                                                        rel=1e-6)


def _motor(bench: dict) -> dict:
    bench["actuator"] = "motor"
    return bench


def test_motor_steady_speed_and_work(bench: dict) -> None:
    m = _motor(bench)["motor"]
    m["load_torque"] = 2.0
    plant = Plant(bench)
    u = 3.0
    times, power = [], []
    for k in range(1, 1501):
        plant.advance(k * 1e-3, u)
        times.append(plant.time)
        power.append(plant.sample().power)
    d, eta_hm = m["displacement"], m["hydromechanical_efficiency"]
    leak = d * m["nominal_speed"] * (1 / m["volumetric_efficiency"] - 1) / m[
        "nominal_pressure_drop"]
    p_s, p_t = P_ATM + 100e5, P_ATM

    def equations(z: np.ndarray) -> list[float]:
        p_a, p_b, w = z[0] * 1e6, z[1] * 1e6, z[2] * 100
        q_motor = d * w + leak * (p_a - p_b)
        q_a = _q(_k(u, True), p_s - p_a) - _q(_k(u, False), p_a - p_t)
        q_b = _q(_k(u, False), p_s - p_b) - _q(_k(u, True), p_b - p_t)
        torque = eta_hm * d * (p_a - p_b) - m["viscous"] * w - m["load_torque"]
        return [(q_a - q_motor) * 1e5, (q_b + q_motor) * 1e5, torque]

    p_a, p_b, w = fsolve(equations, [7.0, 3.0, 1.0], xtol=1e-13)
    s = plant.sample()
    assert s.velocity == pytest.approx(w * 100, rel=1e-4)
    assert s.p_a == pytest.approx(p_a * 1e6, rel=1e-4)
    assert s.p_b == pytest.approx(p_b * 1e6, rel=1e-4)
    work = np.trapezoid(power, times)
    assert plant.sample().work == pytest.approx(work, rel=2e-3)
    assert s.power == pytest.approx(s.effort * s.velocity)


def test_pump_relief_valve_pressure_with_the_valve_closed(bench: dict) -> None:
    """Q_pump = Q_PRV + the valve's leakage: solved for pS by hand."""
    bench["supply"]["type"] = "pump"
    plant = Plant(bench)
    _advance(plant, 1.0, 0.0)
    pump = bench["supply"]["pump"]
    q_pump = pump["volumetric_efficiency"] * pump["displacement"] * pump["speed"]
    relief = bench["supply"]["relief"]
    gain = q_pump / (relief["full_flow_pressure"] - relief["cracking_pressure"])
    leakage = plant.sample().q_supply

    def balance(p_gauge: float) -> float:
        return q_pump - gain * max(p_gauge - relief["cracking_pressure"], 0.0) - leakage

    expected = brentq(balance, 0.0, 200e5) + P_ATM
    assert plant.sample().p_supply == pytest.approx(expected, rel=1e-6)
    assert plant.state[L.INT_PRV] > 0


def test_pressure_controlled_pump_settles_where_delivery_meets_demand(bench: dict) -> None:
    bench["supply"]["type"] = "pressure_controlled"
    plant = Plant(bench)
    _advance(plant, 2.0, 0.0)
    pc = bench["supply"]["pressure_control"]
    demand = plant.sample().q_supply
    expected = P_ATM + pc["set_pressure"] - demand / pc["gain"]
    assert plant.sample().p_supply == pytest.approx(expected, rel=1e-6)


def test_nan_state_is_reported_with_time_and_state(bench: dict) -> None:
    plant = Plant(bench)
    plant.advance(0.001, 0.0)
    plant.integrator.state[L.PA] = float("nan")
    with pytest.raises(SolverError) as info:
        plant.advance(0.002, 0.0)
    text = str(info.value)
    assert "t = 0.001" in text and "p_a=nan" in text and "NaN" in text


def test_asymmetric_edges_replace_the_datasheet_values(bench: dict) -> None:
    """A per-edge K (e.g. a bigger meter-out edge) changes only that edge's flow."""
    bench["valve"]["edges"] = {"at": {"k_full": 2 * K10, "k_zero": None, "overlap": None},
                               "pa": None, "pb": None, "bt": None}
    plant = _valve_test(bench, 30e5, 60e5)
    u = -10.0
    plant.integrator.state[L.U] = u
    plant.integrator.evaluate(u)
    s = plant.sample()
    p_s, p_a, p_b, p_t = P_ATM + 100e5, P_ATM + 30e5, P_ATM + 60e5, P_ATM
    assert s.q_a == pytest.approx(-2 * K10 * math.sqrt(p_a - p_t), rel=1e-9)
    assert s.q_b == pytest.approx(K10 * math.sqrt(p_s - p_b), rel=1e-9)


def test_triangular_groove_edge_follows_eq_2_33(bench: dict) -> None:
    """PA with two 30 deg triangular grooves opening 2 mm at 10 V: at 5 V, x = 1 mm and
    A = n tan(alpha) x^2 (Eq. 2.33); the other edges keep the datasheet table."""
    bench["valve"]["edges"] = {"pa": {"k_full": None, "k_zero": None, "overlap": None,
                                      "geometry": {"shape": "triangular", "count": 2,
                                                   "angle": math.radians(30.0),
                                                   "max_opening": 2e-3, "width": None,
                                                   "diameter": None,
                                                   "discharge_coefficient": 0.61,
                                                   "leakage": 0.0}},
                               "pb": None, "at": None, "bt": None}
    plant = _valve_test(bench, 30e5, 60e5)
    p_s, p_a, p_t = P_ATM + 100e5, P_ATM + 30e5, P_ATM
    rho = bench["fluid"]["density"]
    for u, x in ((5.0, 1e-3), (2.5, 0.5e-3), (10.0, 2e-3)):
        plant.integrator.state[L.U] = u
        plant.integrator.evaluate(u)
        area = 2 * math.tan(math.radians(30.0)) * x * x
        q_pa = 0.61 * area * math.sqrt(2 / rho) * math.sqrt(p_s - p_a)
        q_at = _q(_k(u, False), p_a - p_t)
        assert plant.sample().q_a == pytest.approx(q_pa - q_at, rel=1e-9)
