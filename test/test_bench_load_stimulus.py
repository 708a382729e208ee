"""A load force that follows a stimulus in time (the scenario's ``load:``), beside F(x).

The cylinder is held by the closed-centre valve at 0 V without leakage, with viscous friction
only: a step load changes p_A A_A - p_B A_B by the step at steady state (force balance),
and under a ramp the piston moves as the linear mass-spring-damper of the oil columns,
m x'' + b x' + k_h x = -F(t) (F held over each tick, as the plant holds it) with
k_h = Be (A_A^2 / V_A + A_B^2 / V_B), solved here by scipy.
The offline run (one compiled schedule) and the plant ticked one step at a time (as the
plant node does) share simulation/plant.py and agree bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrobench.config.errors import ConfigError
from hydrobench.config.scenario import load_scenario
from hydrobench.model import layout as L
from hydrobench.simulation.offline import make_plant, run

REPO = Path(__file__).resolve().parents[1]
B = 2000.0
"""N s/m, the viscous friction."""


def _scenario(tmp_path: Path, load: str, duration: float = 2.0):  # noqa: ANN202
    folder = tmp_path / "scenarios"
    folder.mkdir(exist_ok=True)
    (tmp_path / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / "held.yaml"
    path.write_text(f"""bench: ../bench.yaml
circuit: open_loop
duration: {duration} s
bench_overrides:
  valve: {{leakage_flow: 0 l/min}}
  cylinder: {{initial_position: 150 mm, load_force: 1 kN}}
  friction: {{static_force: 0 N, coulomb_force: 0 N, viscous: {B} N*s/m}}
  solver: {{method: adaptive, rtol: 1e-9, max_step: 1 ms}}
stimulus: {{kind: steps, initial: 0 V}}
load: {load}
""", encoding="utf-8")
    return load_scenario(path)


def test_a_step_load_changes_the_held_pressures_by_its_force(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "{kind: steps, initial: 0 kN, steps: [[0.5003 s, 4 kN]]}")
    rec = run(scenario, progress=False)
    plant = make_plant(scenario)
    a_a, a_b = plant.params[L.AREA_A], plant.params[L.AREA_B]
    t = rec["time"]
    net = rec["p_a"] * a_a - rec["p_b"] * a_b + B * rec["velocity"]
    before, after = (t > 0.3) & (t < 0.5), t > 1.5
    p_atm = plant.params[L.P_ATM]
    atm = p_atm * (a_a - a_b)                  # the rod side's atmosphere on the rod area
    assert np.mean(net[before]) - atm == pytest.approx(1e3, rel=1e-3)
    assert np.mean(net[after]) - atm == pytest.approx(5e3, rel=1e-3)
    assert np.mean(rec["p_a"][after] - rec["p_a"][before].mean()) > 0.0
    # the step lands on its own time (between ticks): nothing moves before it
    assert rec["p_a"][t <= 0.500] == pytest.approx(rec["p_a"][0], abs=1.0)


def test_a_ramp_load_moves_the_piston_as_the_oil_springs_say(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "{kind: ramp, start_value: 0 N, end_value: 3 kN, "
                                   "start: 0.2 s, end: 1.2 s}")
    rec = run(scenario, progress=False)
    p = make_plant(scenario).params
    x0 = 0.15
    v_a = p[L.V0_A] + p[L.AREA_A] * x0
    v_b = p[L.V0_B] + p[L.AREA_B] * (p[L.STROKE] - x0)
    k_h = p[L.BETA] * (p[L.AREA_A] ** 2 / v_a + p[L.AREA_B] ** 2 / v_b)
    m = p[L.MASS]

    def force(t: float) -> float:
        held = math.floor(t * 1000.0 + 1e-9) / 1000.0       # held over each 1 ms tick
        return 3e3 * min(max((held - 0.2) / 1.0, 0.0), 1.0)

    def rhs(t: float, z: np.ndarray) -> list[float]:
        return [z[1], (-force(t) - B * z[1] - k_h * z[0]) / m]

    t = rec["time"]
    sol = solve_ivp(rhs, (0.0, t[-1]), [0.0, 0.0], t_eval=t, method="LSODA", rtol=1e-10,
                    atol=1e-13, max_step=1e-3)
    moved = rec["position"] - rec["position"][0]
    assert np.min(moved) == pytest.approx(-3e3 / k_h, rel=0.01)          # quasi-static end
    np.testing.assert_allclose(moved, sol.y[0], atol=0.01 * 3e3 / k_h)
    # the ramp's speed -F'/k_h = 3.6e-4 m/s, with the oil columns' 92 Hz ringing at its kinks
    assert np.max(np.abs(rec["velocity"] - sol.y[1])) < 0.02 * 3e3 / k_h


def test_ticked_plant_and_offline_run_share_the_load(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "{kind: square, amplitude: 2 kN, frequency: 5 Hz, "
                                   "offset: 2 kN}", duration=0.4)
    bench = dict(scenario.bench, solver={**scenario.bench["solver"], "method": "fixed"})
    from dataclasses import replace

    fixed = replace(scenario, bench=bench)
    rec = run(fixed, progress=False)
    plant = make_plant(fixed)
    p_a = [plant.state[L.PA]]
    for k in range(1, 401):
        plant.advance(k * 1_000_000 / 1e9, 0.0)          # the schedule's own times
        p_a.append(plant.state[L.PA])
    np.testing.assert_array_equal(np.array(p_a), rec["p_a"])
    assert np.ptp(rec["p_a"]) > 20e5                     # 4 kN swings on A_A: ~30 bar


def test_a_bad_load_names_the_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"load\.end_value"):
        _scenario(tmp_path, "{kind: ramp, start_value: 0 N, end_value: 3 bar, end: 1 s}")
