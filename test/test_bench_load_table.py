"""A load along the stroke: the table F(x) and its equivalent mass m(x) (model.load).

The steady extension speed at each position comes from a root finder on the valve's and
the cylinder's equations written out here; the equivalent mass is checked by the work
balance of Lagrange's equation, 1/2 m(x) v^2 gained = hydraulic work - load work.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrobench.config.bench import BENCH
from hydrobench.config.errors import ConfigError
from hydrobench.config.schema import validate
from hydrobench.model import layout as L
from hydrobench.model.load import table_load
from hydrobench.model.params import valve_k_values
from hydrobench.simulation.plant import Plant

POSITION = [0.0, 0.1, 0.2, 0.3]
FORCE = [5e3, 20e3, 8e3, 12e3]


def _frictionless(bench: dict[str, Any]) -> dict[str, Any]:
    bench["friction"].update(static_force=0.0, coulomb_force=0.0, viscous=2000.0)
    bench["valve"]["leakage_flow"] = 0.0
    bench["cylinder"]["initial_position"] = 0.02
    return bench


def test_table_is_linear_between_points_and_held_beyond(bench: dict[str, Any]) -> None:
    bench["cylinder"]["load_force"] = 1e3
    bench["cylinder"]["load_table"] = {"position": POSITION, "force": FORCE,
                                       "mass": [100.0, 300.0, 300.0, 200.0], "scale": 2.0}
    p = Plant(bench).params
    for x in (-0.05, 0.0, 0.03, 0.1, 0.17, 0.3, 0.4):
        force, mass, slope = table_load(x, p)
        assert force == pytest.approx(1e3 + 2.0 * np.interp(x, POSITION, FORCE))
        assert mass == pytest.approx(np.interp(x, POSITION, [100.0, 300.0, 300.0, 200.0]))
    assert table_load(0.05, p)[2] == pytest.approx(2000.0)          # 200 kg over 0.1 m
    assert table_load(0.35, p)[2] == 0.0


def test_extension_speed_follows_the_load_along_the_stroke(bench: dict[str, Any]) -> None:
    """Valve at 4 V: at each x, Q_PA = K sqrt(ps - pA) = A_A v and Q_BT = K sqrt(pB) =
    A_B v with pA A_A - pB A_B = F(x) + b v (slides' orifice and force equations). The
    table changes slowly enough that the oil's compression (V/Be dp/dt) stays < 0.5 %."""
    bench = _frictionless(bench)
    force = [0.5 * f for f in FORCE]
    bench["cylinder"]["load_table"] = {"position": POSITION, "force": FORCE, "mass": None,
                                       "scale": 0.5}
    plant = Plant(bench)
    p = plant.params
    k10, k0 = valve_k_values(bench["valve"])
    k = k0 + (k10 - k0) * 0.4
    ps = bench["supply"]["pressure"]
    a_a, a_b, b = p[L.AREA_A], p[L.AREA_B], bench["friction"]["viscous"]

    def speed(x: float) -> float:
        load = float(np.interp(x, POSITION, force))

        def balance(v: float) -> float:
            p_a = ps - (a_a * v / k) ** 2
            p_b = (a_b * v / k) ** 2
            return p_a * a_a - p_b * a_b - load - b * v

        return brentq(balance, 1e-6, 2.0)

    checked = 0
    t = 0.0
    while plant.state[L.X] < 0.28 and t < 5.0:
        t += 0.01
        plant.advance(t, 4.0)
        x = plant.state[L.X]
        if t > 0.1 and all(abs(x - xi) > 0.02 for xi in POSITION):
            assert plant.state[L.V] == pytest.approx(speed(x), rel=0.01)
            checked += 1
    assert checked > 10


def test_equivalent_mass_keeps_the_work_balance(bench: dict[str, Any]) -> None:
    """No friction: d/dt(1/2 m(x) v^2) = (F_hyd - F(x)) v, so between two instants
    1/2 m v^2 changes by the hydraulic work less the load's work int F dx."""
    bench = _frictionless(bench)
    bench["friction"]["viscous"] = 0.0
    mass = [50.0, 800.0, 150.0, 600.0]
    bench["cylinder"]["load_table"] = {"position": POSITION, "force": FORCE, "mass": mass,
                                       "scale": 0.1}
    plant = Plant(bench)
    plant.advance(0.05, 6.0)
    y0 = plant.state.copy()
    mass_term = 0.0                              # int 1/2 m'(x) v^3 dt, what it contributes
    for k in range(1, 551):
        plant.advance(0.05 + k * 1e-3, 6.0)
        _, _, slope = table_load(plant.state[L.X], plant.params)
        mass_term += 0.5 * slope * plant.state[L.V] ** 3 * 1e-3
    y1 = plant.state.copy()
    assert y1[L.X] - y0[L.X] > 0.015

    def kinetic(y: np.ndarray) -> float:
        return 0.5 * float(np.interp(y[L.X], POSITION, mass)) * y[L.V] ** 2

    xs = np.linspace(y0[L.X], y1[L.X], 20001)
    load_work = 0.1 * float(np.trapezoid(np.interp(xs, POSITION, FORCE), xs))
    hydraulic = y1[L.INT_WORK] - y0[L.INT_WORK]
    gained = kinetic(y1) - kinetic(y0)
    tolerance = 2e-3 * hydraulic
    assert gained == pytest.approx(hydraulic - load_work, abs=tolerance)
    assert abs(mass_term) > 5.0 * tolerance      # the balance tells the term apart


@pytest.mark.parametrize(("table", "key", "problem"), [
    ({"position": [0, 100, 200], "force": [1, 2]}, "cylinder.load_table.force", "one value"),
    ({"position": [100, 50], "force": [1, 2]}, "cylinder.load_table.position", "increase"),
    ({"position": [0, 100], "force": [1, 2], "mass": [1, -2]}, "cylinder.load_table.mass",
     ""),
])
def test_bad_load_tables_are_reported(table: dict[str, Any], key: str, problem: str) -> None:
    with pytest.raises(ConfigError) as info:
        validate({"cylinder": {"load_table": table}}, BENCH, "bench.yaml")
    assert key in str(info.value) and problem in str(info.value)


def test_datasheet_units_of_the_table() -> None:
    cfg = validate({"cylinder": {"load_table": {"position": [0, "150 mm", 300],
                                                "force": ["2 kN", 3, "4000 N"]}}},
                   BENCH, "bench.yaml")
    table = cfg["cylinder"]["load_table"]
    assert table["position"] == pytest.approx([0.0, 0.15, 0.3])
    assert table["force"] == pytest.approx([2e3, 3e3, 4e3])
    assert table["scale"] == 1.0 and table["mass"] is None
    assert math.isclose(table["force"][1], 3000.0)
