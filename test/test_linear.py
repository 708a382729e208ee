"""Linearisation of the bench, the hydraulic natural frequency, the volume-orifice exercise."""

from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import linear as LN
from hydrobench.model import layout as L

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"


@pytest.fixture()
def bench() -> dict[str, Any]:
    """A private copy of the shipped bench (config/bench.yaml), SI."""
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    return load(SCENARIOS.parent / "bench.yaml", BENCH)


def frictionless(bench: dict[str, Any], viscous: float = 0.0) -> dict[str, Any]:
    b = copy.deepcopy(bench)
    b["friction"].update(coulomb_force=0.0, static_force=0.0, viscous=viscous)
    return b


def symmetric(bench: dict[str, Any]) -> dict[str, Any]:
    """Equal areas (a 0.1 mm 'rod': A_B/A_A = 1 - 6e-6) and volumes, piston centred."""
    b = frictionless(bench)
    b["cylinder"]["rod"] = 1e-4
    return b


def test_spool_row_of_the_jacobian_is_the_first_order_lag(bench: dict[str, Any]) -> None:
    # chapter Eq. 2.127: dU/dt = (U_in - U)/tau
    model = LN.linearize(bench)
    row = model.states.index(L.U)
    tau = bench["valve"]["tau"]
    assert model.a[row, row] == pytest.approx(-1.0 / tau, rel=1e-6)
    assert model.b[row] == pytest.approx(1.0 / tau, rel=1e-6)
    others = [j for j in range(len(model.states)) if j != row]
    assert np.all(model.a[row, others] == 0.0)


def test_symmetric_cylinder_natural_frequency_is_the_papers(bench: dict[str, Any]) -> None:
    # paper Eq. 12: w_h = 2 A sqrt(Be/(m V_t)), A = pi/4 (40 mm)^2, V_t = 2 (V0 + A S/2)
    b = symmetric(bench)
    area = math.pi / 4.0 * 0.04 ** 2
    v_t = 2.0 * (97e-6 + area * 0.15)
    expected = 2.0 * area * math.sqrt(1.0e9 / (25.0 * v_t))
    mode = LN.hydraulic_mode(LN.linearize(b))
    assert mode.natural_frequency == pytest.approx(expected, rel=0.02)
    assert LN.omega_h_symmetric(area, 1.0e9, 25.0, v_t) == pytest.approx(expected, rel=1e-12)
    assert mode.damping < 0.05
    ring = LN.free_oscillation(b)
    assert ring.frequency == pytest.approx(expected, rel=0.03)


def test_asymmetric_cylinder_off_centre_follows_the_two_chamber_formula(
        bench: dict[str, Any]) -> None:
    # w_h^2 = Be (A_A^2/V_A + A_B^2/V_B)/m with the volumes at x = 60 mm
    b = frictionless(bench)
    b["cylinder"]["initial_position"] = 0.06
    a_a = math.pi / 4.0 * 0.04 ** 2
    a_b = math.pi / 4.0 * (0.04 ** 2 - 0.025 ** 2)
    v_a, v_b = 97e-6 + a_a * 0.06, 97e-6 + a_b * 0.24
    expected = math.sqrt(1.0e9 * (a_a ** 2 / v_a + a_b ** 2 / v_b) / 25.0)
    assert LN.formula_frequencies(b)["two_chamber"] == pytest.approx(expected, rel=1e-12)
    assert LN.hydraulic_mode(LN.linearize(b)).natural_frequency == pytest.approx(expected,
                                                                                rel=0.02)
    assert LN.free_oscillation(b).frequency == pytest.approx(expected, rel=0.03)


def test_damping_of_the_symmetric_cylinder_follows_eq_13(bench: dict[str, Any]) -> None:
    # zeta = (K_ce/A) sqrt(Be m/V_t) + b/(4A) sqrt(V_t/(Be m)), with K_ce the load-flow
    # pressure coefficient of the centred valve, half the per-port dq/dp from the model
    b = symmetric(bench)
    b["friction"]["viscous"] = 300.0
    model = LN.linearize(b, outputs=("q_a",))
    kc_port = -model.c[0, model.states.index(L.PA)]
    area = math.pi / 4.0 * 0.04 ** 2
    v_t = 2.0 * (97e-6 + area * 0.15)
    expected = LN.damping_h(kc_port / 2.0, area, 1.0e9, 25.0, v_t, viscous=300.0)
    assert LN.hydraulic_mode(model).damping == pytest.approx(expected, rel=0.05)


def test_motor_natural_frequency(bench: dict[str, Any]) -> None:
    b = copy.deepcopy(bench)
    b["actuator"] = "motor"
    m = b["motor"]
    d = m["displacement"]
    expected = math.sqrt(m["hydromechanical_efficiency"] * 1.0e9 * d ** 2
                         * (1.0 / m["line_volume_a"] + 1.0 / m["line_volume_b"])
                         / m["inertia"])
    mode = LN.hydraulic_mode(LN.linearize(b))
    assert mode.natural_frequency == pytest.approx(expected, rel=0.02)


def test_friction_at_rest_overdamps_the_linear_model(bench: dict[str, Any]) -> None:
    with pytest.raises(AnalysisError, match="overdamped"):
        LN.hydraulic_mode(LN.linearize(bench))


def test_volume_orifice_exercise_matches_its_tau() -> None:
    # slides: V = 2e-3 m^3, Kf = 1.6e9 Pa, R = 1e9 Pa s/m^3 -> C = V/Kf, tau = R C = 1.25 ms
    info = LN.volume_orifice()
    assert info["tau"] == pytest.approx(1e9 * 2e-3 / 1.6e9, rel=1e-12)
    assert info["gain"] == 1e9
    t = np.linspace(0.0, 10e-3, 20001)
    p = LN.volume_orifice_step(2e-3, 1.6e9, 1e9, 1e-4, t)
    assert p[-1] == pytest.approx(1e9 * 1e-4, rel=1e-3)
    t63 = np.interp(1.0 - math.exp(-1.0), p / (1e9 * 1e-4), t)
    assert t63 == pytest.approx(1.25e-3, rel=1e-3)


def test_volume_orifice_command(tmp_path: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli import control as cli_control

    parser = argparse.ArgumentParser()
    cli_control.register(parser.add_subparsers(dest="command", required=True))
    png = tmp_path / "vo.png"
    args = parser.parse_args(["volume-orifice", "--json", "--plot", str(png)])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tau"] == pytest.approx(1.25e-3)
    assert data["time_to_63_percent_numeric_s"] == pytest.approx(1.25e-3, rel=5e-3)
    assert png.stat().st_size > 1000


def test_natural_frequency_command(capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli import control as cli_control
    parser = argparse.ArgumentParser()
    cli_control.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["natural-frequency", str(SCENARIOS / "position_servo.yaml"),
                              "--json"])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["linear_natural_frequency_rad_s"] == pytest.approx(
        data["formulas_rad_s"]["two_chamber"], rel=0.02)
    assert data["nonlinear_ringing_rad_s"] == pytest.approx(
        data["linear_damped_frequency_rad_s"], rel=0.03)
