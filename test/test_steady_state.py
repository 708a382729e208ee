"""Steady states of the simulation against the algebraic solution of the same equations.

The expected values come from a root finder on hand-written orifice and force
balances (slides' K table, Eq. 2.13 far from the smoothing band), not from the
model code.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import fsolve

from hydrobench.config.scenario import load_scenario
from hydrobench.simulation.offline import run

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"



def _k(u: float, k0: float, k10: float, opens_positive: bool) -> float:
    """The slides' 3-point table [-10, 0, 10] V -> [0, K0, K10] (or mirrored)."""
    s = u if opens_positive else -u
    return k0 * (1 + s / 10) if s < 0 else k0 + (k10 - k0) * s / 10


def test_piston_speed_and_pressures_during_the_minus_2_volt_step() -> None:
    scenario = load_scenario(SCENARIOS / "open_loop_step.yaml")
    rec = run(scenario, progress=False)
    b = scenario.bench
    k10 = (40 / 60000) / math.sqrt(35e5)
    k0 = (0.45 / 60000) / math.sqrt(50e5)
    u = -2.0
    k_pa, k_bt = _k(u, k0, k10, True), _k(u, k0, k10, True)
    k_pb, k_at = _k(u, k0, k10, False), _k(u, k0, k10, False)
    p_atm = 101325.0
    p_s, p_t = p_atm + 100e5, p_atm
    area_a = math.pi / 4 * 0.040**2
    area_b = math.pi / 4 * (0.040**2 - 0.025**2)
    fr = b["friction"]

    def friction(v: float) -> float:
        level = fr["coulomb_force"] + (fr["static_force"] - fr["coulomb_force"]) * math.exp(
            -(v / fr["stribeck_velocity"]) ** 2)
        return level * math.tanh(v / fr["sign_velocity"]) + fr["viscous"] * v

    def equations(z: np.ndarray) -> list[float]:
        p_a, p_b, v = z[0] * 1e6, z[1] * 1e6, z[2]
        q_a = k_pa * math.sqrt(p_s - p_a) - k_at * math.sqrt(p_a - p_t)
        q_b = k_pb * math.sqrt(p_s - p_b) - k_bt * math.sqrt(p_b - p_t)
        force = (p_a - p_atm) * area_a - (p_b - p_atm) * area_b - friction(v)
        return [(q_a - area_a * v) * 1e5, (q_b + area_b * v) * 1e5, force / 1e3]

    p_a, p_b, v = fsolve(equations, [4.0, 8.0, -0.1], xtol=1e-13)
    expected = {"p_a": p_a * 1e6, "p_b": p_b * 1e6, "velocity": v}
    i = int(np.searchsorted(rec["time"], 4.0))
    assert rec["position"][i] > 0.0, "the piston must still be moving, not at its stop"
    for name, value in expected.items():
        assert rec[name][i] == pytest.approx(value, rel=5e-3), name
    assert v < -0.05
