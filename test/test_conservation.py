"""Oil is conserved, the fluid balance closes, and the piston never leaves its stroke."""

from __future__ import annotations

import numpy as np
import pytest

from hydrobench.model import layout as L
from hydrobench.simulation.plant import Plant


def _volumes(state: np.ndarray, params: np.ndarray) -> tuple[float, float]:
    x = state[L.X]
    return (params[L.V0_A] + params[L.AREA_A] * x,
            params[L.V0_B] + params[L.AREA_B] * (params[L.STROKE] - x))


def test_closed_valve_without_leakage_conserves_oil(bench: dict) -> None:
    """With every edge shut and no seal leakage a pushed piston only compresses oil:
    Eq. 2.23 with dq = 0 integrates to V * exp(p / Be) = const in each chamber."""
    bench["valve"]["leakage_flow"] = 0.0
    bench["cylinder"]["load_force"] = 3000.0
    bench["cylinder"]["initial_pressure_a"] = 20e5
    bench["cylinder"]["initial_pressure_b"] = 20e5
    plant = Plant(bench)
    beta = plant.params[L.BETA]
    v_a0, v_b0 = _volumes(plant.state, plant.params)
    inv_a0 = v_a0 * np.exp(plant.state[L.PA] / beta)
    inv_b0 = v_b0 * np.exp(plant.state[L.PB] / beta)
    moved = 0.0
    for k in range(1, 501):
        plant.advance(k * 1e-3, 0.0)
        v_a, v_b = _volumes(plant.state, plant.params)
        moved = max(moved, abs(plant.state[L.X] - 0.15))
        assert v_a * np.exp(plant.state[L.PA] / beta) == pytest.approx(inv_a0, rel=1e-9)
        assert v_b * np.exp(plant.state[L.PB] / beta) == pytest.approx(inv_b0, rel=1e-9)
    assert moved > 1e-5, "the load must actually move the piston for this test to mean much"
    assert plant.state[L.INT_QP] == 0.0 and plant.state[L.INT_QT] == 0.0


@pytest.mark.parametrize("supply", ["ideal", "pump"])
def test_fluid_balance_closes_with_leakage(bench: dict, supply: str) -> None:
    """Valve leakage, seal leakage, a moving piston (and a pump with relief valve):
    what enters through P minus what leaves through T is the change of the chambers'
    volume plus the oil stored by compression, and the pump's delivery is what the
    valve and the relief valve took plus the supply line's compression."""
    bench["cylinder"]["internal_leakage"] = 2e-12
    bench["supply"]["type"] = supply
    plant = Plant(bench)
    v_a0, v_b0 = _volumes(plant.state, plant.params)
    t = 0.0
    for command, duration in ((0.0, 0.3), (3.0, 0.4), (-2.0, 0.5), (0.0, 0.3)):
        for _ in range(int(round(duration * 1000))):
            t += 1e-3
            plant.advance(t, command)
    y = plant.state
    v_a, v_b = _volumes(y, plant.params)
    into_valve = y[L.INT_QP] - y[L.INT_QT]
    stored = (v_a - v_a0) + y[L.INT_COMP_A] + (v_b - v_b0) + y[L.INT_COMP_B]
    scale = y[L.INT_QP]
    assert scale > 1e-4, "a real amount of oil must have passed"
    assert abs(y[L.INT_LEAK]) > 1e-7, "the seal leakage must take part"
    assert abs(into_valve - stored) <= 1e-11 * scale  # rounding over ~7500 steps
    if supply == "pump":
        assert y[L.INT_PRV] > 0.0
        supply_balance = y[L.INT_PUMP] - y[L.INT_PRV] - y[L.INT_COMP_S] - y[L.INT_QP]
        assert abs(supply_balance) <= 1e-12 * y[L.INT_PUMP]


@pytest.mark.parametrize("command", [10.0, -10.0])
def test_piston_never_leaves_the_stroke_and_stops_dead(bench: dict, command: float) -> None:
    plant = Plant(bench)
    stroke = plant.params[L.STROKE]
    positions, speeds = [], []
    for k in range(1, 3001):
        plant.advance(k * 1e-3, command)
        positions.append(plant.state[L.X])
        speeds.append(plant.state[L.V])
    positions = np.array(positions)
    speeds = np.array(speeds)
    assert positions.min() >= 0.0 and positions.max() <= stroke
    end = stroke if command > 0 else 0.0
    at_stop = np.abs(positions - end) <= 1e-12
    assert at_stop.any(), "the piston should reach its stop at full opening"
    hit = int(np.argmax(at_stop))
    assert np.all(np.abs(speeds[hit:]) <= 1e-12), "an inelastic stop neither bounces nor pushes"
    assert np.all(at_stop[hit:])


def test_stops_create_no_energy(bench: dict) -> None:
    """Hitting the stop at speed, the kinetic energy goes to zero (never returned)."""
    plant = Plant(bench)
    plant.advance(0.001, 10.0)
    speeds = []
    for k in range(2, 2500):
        plant.advance(k * 1e-3, 10.0)
        speeds.append(plant.state[L.V])
    peak = max(speeds)
    assert peak > 0.3
    assert abs(speeds[-1]) <= 1e-12
    assert min(speeds[speeds.index(peak):]) >= -1e-12, "no rebound off the stop"
