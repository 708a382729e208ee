"""Chapter-2 components placed in the bench with the hydraulic motor (circuit 3) and the
pressure-controlled pump: a counterbalance valve or a 2-way flow control valve in motor
line A, an accumulator or a dynamic relief valve on the pressure-controlled supply.

Each steady state is checked against a hand calculation or a root finder on the chapter's
equations written out here (Eq. numbers in the comments); the runs use the default
real-time step.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from scipy.optimize import brentq
from test_bench_components import compensated_flow, nominal_flow, run_ticks

from hydrobench.config.bench import component_values
from hydrobench.config.components import COMPONENTS_DIR
from hydrobench.config.loader import load_yaml
from hydrobench.model import layout as L
from hydrobench.simulation.plant import Plant

D_MOTOR = 10e-6 / (2.0 * math.pi)     # 10 cm^3/rev in m^3/rad


def _motor(bench: dict[str, Any], **motor: Any) -> dict[str, Any]:
    """The motor actuator, leak-free (eta_vol = 1: G_leak = 0), with ``motor`` changes."""
    bench["actuator"] = "motor"
    bench["motor"].update(displacement=D_MOTOR, volumetric_efficiency=1.0, **motor)
    return bench


def _cone_area(x: float, d: float, alpha: float) -> float:
    """Poppet flow area pi x sin(a) (d - x/2 sin(2a)), Eq. 2.31."""
    return math.pi * x * math.sin(alpha) * (d - 0.5 * x * math.sin(2.0 * alpha))


def _leakage(p_gauge: float, valve: dict[str, Any]) -> float:
    """P->T leakage of the zero-lapped valve at 0 V, motor at rest (q_A = q_B = 0).

    Each edge is K0 = (q_leak/2) / sqrt(dp_leak/2); with no flow into a line, P->A and
    A->T pass the same flow, so p_A sits halfway and each path passes K0 sqrt(p/2)."""
    k0 = 0.5 * valve["leakage_flow"] / math.sqrt(0.5 * valve["leakage_pressure_drop"])
    return 2.0 * k0 * math.sqrt(0.5 * p_gauge)


def _orifice_drop(q: float, k: float, dp0: float) -> float:
    """dp of a turbulent orifice passing q: q = K step(dp) sqrt|dp| (Eq. 2.13), with the
    smoothed step -1 + 2 xi^2 (3 - 2 xi), xi = (dp + dp0) / (2 dp0) for |dp| < dp0
    (Eq. 2.14)."""
    def flow(dp: float) -> float:
        xi = (dp + dp0) / (2.0 * dp0)
        step = 1.0 if dp >= dp0 else -1.0 + 2.0 * xi * xi * (3.0 - 2.0 * xi)
        return k * step * math.sqrt(dp) - abs(q)

    if q == 0.0:
        return 0.0
    return math.copysign(brentq(flow, 0.0, max((q / k) ** 2, dp0), xtol=1e-9), q)


_ACCUMULATOR = {"volume": "1 l", "precharge": "50 bar", "kappa": 1.0, "port_diameter": "10 mm",
                "flow_coefficient": 0.7, "density": "880 kg/m^3",
                "atmospheric_pressure": "1.01325 bar", "smoothing": "1e4 Pa"}


def _accumulator_bench(bench: dict[str, Any]) -> dict[str, Any]:
    """Pressure-controlled pump from the 50 bar precharge, empty accumulator, the valve
    leak-free (shut at 0 V), the static relief far above the set pressure."""
    bench = _motor(bench, initial_pressure_a=20e5, initial_pressure_b=20e5)
    bench["supply"].update(type="pressure_controlled", pressure=50e5)
    bench["supply"]["relief"].update(cracking_pressure=150e5, full_flow_pressure=160e5)
    bench["supply"]["accumulator"] = {"parameters": _ACCUMULATOR, "initial_oil_volume": 0.0}
    bench["valve"]["leakage_flow"] = 0.0
    return bench


def test_counterbalance_valve_holds_the_motor_load_torque(bench: dict[str, Any]) -> None:
    """Valve at 0 V, 10 N m turning the shaft backwards (it would pump B -> A): the
    counterbalance valve in line A stays shut, the leak-free motor does not turn and line
    A carries the load, eta_hm D (p_A - p_B) = T_load; line B and the line node A sit
    halfway between supply and tank (the valve's symmetric leakage, no flow)."""
    torque = 10.0
    bench = _motor(bench, load_torque=torque)
    bench["lines"]["a"]["counterbalance"] = {"parameters": "counterbalance_valve"}
    plant = Plant(bench)
    angle = plant.state[L.X]
    run_ticks(plant, 1.0, 0.0)
    y, p = plant.state, plant.params
    eta = bench["motor"]["hydromechanical_efficiency"]
    half = 0.5 * (p[L.P_SUPPLY] + p[L.P_TANK])
    assert y[L.PB] == pytest.approx(half, rel=1e-6)
    assert y[L.PNA] == pytest.approx(half, rel=1e-6)
    p_load = y[L.PB] + torque / (eta * D_MOTOR)                       # J w' = 0
    assert y[L.PA] == pytest.approx(p_load, rel=1e-3)
    assert eta * D_MOTOR * (y[L.PA] - y[L.PB]) == pytest.approx(torque, rel=1e-3)
    # the parameters keep the poppet shut: opening force below the spring (Eq. 2.105)
    v = component_values("counterbalance", "counterbalance_valve")
    a1 = math.pi * (v["poppet_diameter"] ** 2 - v["seat_diameter"] ** 2) / 4.0
    a3 = v["pilot_ratio"] * a1
    opening = (p_load - half) * a1 + (y[L.PB] - half) * a3           # p1, pilot p3 vs p2
    assert opening < 0.8 * v["setting"] * a1
    assert y[L.XCA] == 0.0
    assert abs(y[L.X] - angle) < 1e-6
    assert abs(y[L.V]) < 1e-6


@pytest.mark.parametrize("torque", [0.0, 2.0, 5.0])
def test_flow_control_valve_limits_the_motor_speed(bench: dict[str, Any],
                                                    torque: float) -> None:
    """Meter-in flow control valve in motor line A, valve fully open: the compensator's
    force balance (Eq. 2.88-2.100, 2.95) fixes the flow (Eq. 2.96) and the leak-free motor
    turns at w = q / D whatever its load; the shaft carries eta_hm D (p_A - p_B) = B w + T."""
    bench = _motor(bench, load_torque=torque, inertia=0.002, viscous=0.05)
    bench["lines"]["a"]["flow_control"] = {"parameters": "flow_control_valve_2way",
                                           "orientation": "meter_in"}
    plant = Plant(bench)
    run_ticks(plant, 1.5, 10.0)
    y, p = plant.state, plant.params
    x, q = compensated_flow(y[L.PNA] - p[L.P_TANK], y[L.PA] - p[L.P_TANK])
    assert y[L.XCA] == pytest.approx(x, rel=0.01)
    assert y[L.V] == pytest.approx(q / D_MOTOR, rel=0.01)
    m = bench["motor"]
    shaft = m["hydromechanical_efficiency"] * D_MOTOR * (y[L.PA] - y[L.PB])
    assert shaft == pytest.approx(m["viscous"] * y[L.V] + torque, rel=0.01)
    assert 0.85 * nominal_flow() < y[L.V] * D_MOTOR < 1.02 * nominal_flow()


def test_pressure_controlled_pump_charges_the_accumulator_to_its_set_pressure(
        bench: dict[str, Any]) -> None:
    """kappa = 1, valve shut and leak-free, motor lines blocked: the pump's delivery
    tau Q' = K_p (p_set - p_S) - Q charges the accumulator from its precharge. At rest
    nothing is taken (Q = 0), so p_S = p_set; the gas obeys p V_gas = p0 V_max
    (Eq. 2.123) and the pumped volume is the accumulator's oil plus the supply line's
    compression as the bench books it (INT_COMP_S, Eq. 2.23)."""
    plant = Plant(_accumulator_bench(bench))
    p = plant.params
    p_set = p[L.P_ATM] + bench["supply"]["pressure_control"]["set_pressure"]
    v_max = 1e-3
    p0 = p[L.P_ATM] + 50e5
    k_port = 0.7 * math.pi / 4.0 * 0.01 ** 2 * math.sqrt(2.0 / 880.0)      # Eq. 2.120
    for t in (0.5, 1.0, 2.5):
        run_ticks(plant, t, 0.0)
        y = plant.state
        # the gas pressure is the line pressure less the port's drop (Eq. 2.120)
        p_gas = y[L.PS] - _orifice_drop(plant.integrator.outputs[L.OUT_ACC], k_port, 1e4)
        assert p_gas * (v_max - y[L.V_ACC]) == pytest.approx(p0 * v_max, rel=1e-6)
        balance = y[L.INT_PUMP] - y[L.INT_QP] - y[L.INT_PRV] - y[L.INT_COMP_S] - y[L.V_ACC]
        assert abs(balance) <= 1e-9 * y[L.INT_PUMP]
    assert y[L.PS] == pytest.approx(p_set, rel=1e-5)
    assert y[L.V_ACC] == pytest.approx(v_max * (1.0 - p0 / p_set), rel=1e-5)   # Eq. 2.123
    assert y[L.QPC] == pytest.approx(0.0, abs=1e-8)
    assert y[L.INT_PRV] == 0.0


def test_accumulator_charge_conserves_the_oil_by_the_line_pressure(
        bench: dict[str, Any]) -> None:
    """The same charge from an empty accumulator at its precharge: the pumped volume is
    the accumulator's oil plus the supply line's compression V_S/Be (p_S - p_S0) (Eq. 2.23,
    2.121), counted from the line pressure itself rather than from INT_COMP_S."""
    plant = Plant(_accumulator_bench(bench))
    p = plant.params
    ps0 = plant.state[L.PS]
    for t in (0.01, 0.5):
        run_ticks(plant, t, 0.0)
        y = plant.state
        stored = y[L.V_ACC] + p[L.LINE_V_S] / p[L.BETA] * (y[L.PS] - ps0)
        assert abs(y[L.INT_PUMP] - y[L.INT_QP] - y[L.INT_PRV] - stored) <= 1e-9 * y[
            L.INT_PUMP]


def _relief_bench(bench: dict[str, Any], model: str, setting: str) -> dict[str, Any]:
    """Pressure-controlled pump from 50 bar, the shipped relief valve at ``setting``."""
    raw = load_yaml(COMPONENTS_DIR / f"relief_valve_{model}.yaml")["valve"]
    bench = _motor(bench, initial_pressure_a=20e5, initial_pressure_b=20e5)
    bench["supply"].update(type="pressure_controlled", pressure=50e5)
    bench["supply"]["relief_valve"] = {"model": model, "parameters": dict(raw, setting=setting)}
    return bench


@pytest.mark.parametrize("model, setting", [("spool", "90 bar"), ("poppet", "80 bar")])
def test_relief_valve_below_the_pump_setting_takes_the_excess_flow(
        bench: dict[str, Any], model: str, setting: str) -> None:
    """Relief valve set below the pressure-controlled pump's 100 bar, valve at 0 V: at rest
    the pump delivers Q = min(K_p (p_set - p_S), Q_max), which the relief valve (Eq. 2.67
    or 2.31 with its force balance at x' = 0, Eq. 2.72 or 2.55-2.59) and the valve's
    leakage take; the two together fix p_S and the opening."""
    plant = Plant(_relief_bench(bench, model, setting))
    run_ticks(plant, 1.5, 0.0)
    y, p, out = plant.state, plant.params, plant.integrator.outputs
    v = component_values(f"relief_{model}", bench["supply"]["relief_valve"]["parameters"])
    cd, rho, kj = v["discharge_coefficient"], v["density"], v["spring_rate"]
    control = bench["supply"]["pressure_control"]
    p_set = p[L.P_ATM] + control["set_pressure"]
    pt = p[L.P_TANK]

    def pump(p_s: float) -> float:
        return min(control["gain"] * (p_set - p_s), control["max_flow"])

    if model == "spool":
        d = v["spool_diameter"]
        area = math.pi * d * d / 4.0
        x0 = v["setting"] * area / kj

        def opening(dp: float, q: float) -> float:
            return q / (cd * math.pi * d * math.sqrt(2.0 * dp / rho))      # Eq. 2.67

        def force(dp: float, x: float) -> float:
            return dp * area - kj * (x + x0) - 2.0 * cd * math.pi * d * x * math.cos(
                v["jet_angle"]) * dp                                          # Eq. 2.62-2.65
    else:
        d, alpha, eps = v["seat_diameter"], v["half_angle"], v["flange_factor"]
        x0 = v["setting"] * math.pi * d * d / 4.0 / kj

        def opening(dp: float, q: float) -> float:
            return brentq(lambda x: cd * _cone_area(x, d, alpha) * math.sqrt(2.0 * dp / rho)
                          - q, 0.0, v["max_opening"])                        # Eq. 2.31

        def force(dp: float, x: float) -> float:
            a_diff = math.pi * d * x * math.sin(alpha) * math.cos(alpha)     # Eq. 2.41
            fr = 2.0 * cd * _cone_area(x, d, alpha) * math.cos(alpha) * dp  # Eq. 2.54
            return dp * (math.pi * d * d / 4.0 - a_diff) - (1.0 - eps) * fr - kj * (
                x + x0)                                                       # Eq. 2.55-2.59

    def rest(dp: float) -> float:
        q1 = pump(pt + dp) - _leakage(dp, bench["valve"])                    # Eq. 2.23
        return force(dp, opening(dp, q1))

    # between the setting and the pressure where the pump meets the leakage alone
    shut = brentq(lambda dp: pump(pt + dp) - _leakage(dp, bench["valve"]), 1e5, p_set - pt)
    dp = brentq(rest, v["setting"] * 1.0001, shut - 1.0)
    q1 = pump(pt + dp) - _leakage(dp, bench["valve"])
    assert y[L.PS] - pt == pytest.approx(dp, rel=0.01)
    assert y[L.X_PRV] == pytest.approx(opening(dp, q1), rel=0.01)
    assert out[L.OUT_PRV] == pytest.approx(q1, rel=0.01)
    assert out[L.OUT_QP] == pytest.approx(_leakage(dp, bench["valve"]), rel=0.01)
    assert out[L.OUT_PUMP] == pytest.approx(pump(pt + dp), rel=0.01)
    assert out[L.OUT_PUMP] == pytest.approx(out[L.OUT_PRV] + out[L.OUT_QP], rel=1e-6)
    assert abs(y[L.V]) < 1e-6
