"""Frequency responses: swept and linearised against analytic ones, Bode read-outs."""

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
from hydrobench.analysis import frequency as F
from hydrobench.analysis import linear as LN

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"


@pytest.fixture()
def bench() -> dict[str, Any]:
    """A private copy of the shipped bench (config/bench.yaml), SI."""
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    return load(SCENARIOS.parent / "bench.yaml", BENCH)


def db_and_deg(h: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Largest gain (dB) and phase (deg) deviation of h from ref."""
    ratio = h / ref
    return (float(np.max(np.abs(20.0 * np.log10(np.abs(ratio))))),
            float(np.max(np.abs(np.degrees(np.angle(ratio))))))


def test_held_sine_fundamental_is_the_zero_order_hold_formula() -> None:
    # samples sin(w t_k) held for h: fundamental = sinc(f h) e^{-j pi f h} (-j)
    f, h = 7.0, 1.0 / (7.0 * 16)
    t = np.arange(16 * 5 + 1) * h
    c = F.fundamental_held(t, np.sin(2 * math.pi * f * t), f)
    expected = -1j * np.sinc(f * h) * np.exp(-1j * math.pi * f * h)
    assert c == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_spool_sweep_and_linearisation_match_the_first_order_lag(
        bench: dict[str, Any]) -> None:
    # Eq. 2.127: U/U_in = 1/(tau s + 1); 0.1 to 10 times the corner
    tau = bench["valve"]["tau"]
    corner = 1.0 / (2.0 * math.pi * tau)
    f = np.geomspace(corner / 10.0, 10.0 * corner, 9)
    analytic = F.first_order(f, tau)
    linear = LN.linearize(bench).frequency_response("spool", f)
    swept = F.sine_sweep(F.bench_experiment(bench), f, 1.0, outputs=("spool",))["spool"]
    for h in (linear, swept.response):
        gain, phase = db_and_deg(h, analytic)
        assert gain < 0.5
        assert phase < 2.0


def test_tau_from_the_minus_45_degree_frequency(bench: dict[str, Any]) -> None:
    # Eq. 2.128: tau = 1/(2 pi f_-45), read off a sweep through the corner
    tau = bench["valve"]["tau"]
    corner = 1.0 / (2.0 * math.pi * tau)
    f = np.geomspace(corner / 30.0, 3.0 * corner, 31)
    swept = F.sine_sweep(F.bench_experiment(bench), f, 1.0, outputs=("spool",))["spool"]
    summary = F.bode_summary(swept)
    assert summary["tau_from_f45_s"] == pytest.approx(tau, rel=0.01)
    assert summary["bandwidth_hz"] == pytest.approx(corner, rel=0.02)
    assert summary["f_minus90_hz"] is None     # a first-order lag never reaches -90 deg


def test_tau_through_a_datasheet_point() -> None:
    # at f = 2 f_c a first-order lag has phase -atan 2 and gain -10 log10(5) dB
    tau = 0.004
    f = 2.0 / (2.0 * math.pi * tau)
    assert F.tau_from_point(f, phase_deg=-math.degrees(math.atan(2.0))) == pytest.approx(tau)
    assert F.tau_from_point(f, gain_db=-10.0 * math.log10(5.0)) == pytest.approx(tau)
    with pytest.raises(AnalysisError):
        F.tau_from_point(f, phase_deg=-120.0)


def test_second_order_spool_crosses_minus_90_at_its_natural_frequency(
        bench: dict[str, Any]) -> None:
    b = copy.deepcopy(bench)
    b["valve"].update(dynamics="second_order", natural_frequency=60.0, damping=0.7)
    f = np.geomspace(10.0, 200.0, 25)
    lin = F.FrequencyResponse(f, LN.linearize(b).frequency_response("spool", f), "linearize")
    swept = F.sine_sweep(F.bench_experiment(b), f[::3], 1.0, outputs=("spool",))["spool"]
    assert F.bode_summary(lin)["f_minus90_hz"] == pytest.approx(60.0, rel=0.01)
    assert F.bode_summary(swept)["f_minus90_hz"] == pytest.approx(60.0, rel=0.03)


def test_chirp_estimate_of_the_spool(bench: dict[str, Any]) -> None:
    tau = bench["valve"]["tau"]
    corner = 1.0 / (2.0 * math.pi * tau)
    f = np.geomspace(corner / 5.0, 5.0 * corner, 8)
    est = F.chirp_estimate(F.bench_experiment(bench), corner / 10.0, 10.0 * corner, 1.0,
                           outputs=("spool",), frequencies=f)["spool"]
    gain, phase = db_and_deg(est.response, F.first_order(f, tau))
    assert gain < 0.5
    assert phase < 3.0


def test_closed_loop_sweep_matches_the_closed_loop_linear_model() -> None:
    # frictionless position servo, P control: tick-by-tick sweep against the linear loop
    # (continuous P, Pade of the half-period delay)
    from hydrobench.analysis.sensitivity import with_parameters
    from hydrobench.config.scenario import load_scenario

    sc = load_scenario(SCENARIOS / "position_servo.yaml")
    sc = with_parameters(sc, {"friction.coulomb_force": 0.0, "friction.static_force": 0.0})
    f = np.array([2.0, 8.0, 30.0])
    swept = F.setpoint_sweep(sc, f, 0.001, outputs=("position",))["position"]
    model = LN.closed_loop(LN.linearize(sc.bench, outputs=("position",)), sc.controller,
                           1.0 / sc.rate, "position")
    gain, phase = db_and_deg(swept.response, model.frequency_response("position", f))
    assert gain < 0.5
    assert phase < 3.0


def test_bode_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli import control as cli_control

    parser = argparse.ArgumentParser()
    cli_control.register(parser.add_subparsers(dest="command", required=True))
    png = tmp_path / "bode.png"
    args = parser.parse_args(["bode", str(SCENARIOS / "open_loop_step.yaml"), "--output",
                              "spool", "--fmin", "5", "--fmax", "300", "--points", "12",
                              "--json", "--plot", str(png), "--datasheet-point", "36.67:-45"])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    tau = data["spool_tau_configured_s"]
    assert [s["source"] for s in data["summaries"]] == ["linearize", "sweep"]
    for s in data["summaries"]:
        assert s["tau_from_f45_s"] == pytest.approx(tau, rel=0.02)
    assert data["tau_from_datasheet_point_s"] == pytest.approx(tau, rel=0.01)
    assert png.stat().st_size > 1000
    bad = parser.parse_args(["bode", str(SCENARIOS / "open_loop_step.yaml"), "--output",
                             "pressure"])
    with pytest.raises(AnalysisError, match="unknown signal"):
        bad.func(bad)


def test_sweep_rejects_bad_frequencies(bench: dict[str, Any]) -> None:
    with pytest.raises(AnalysisError):
        F.sine_sweep(F.bench_experiment(bench), np.array([0.0, 1.0]), 1.0, outputs=("spool",))
