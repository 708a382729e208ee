"""Sensitivity: elasticities and global measures on known functions, then on the bench."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import sensitivity as S

REPO = Path(__file__).resolve().parents[1]


def short_step_scenario(tmp_path: Path) -> Path:
    """A 0.3 s open-loop run with a -2 V step at 50 ms (fast to repeat)."""
    path = tmp_path / "short_step.yaml"
    path.write_text(
        f"bench: {REPO / 'config' / 'bench.yaml'}\n"
        "circuit: open_loop\nduration: 0.3 s\n"
        "stimulus: {kind: steps, initial: 0 V, steps: [[0.05 s, -2 V]]}\n", encoding="utf-8")
    return path


def test_parameter_names_resolve() -> None:
    assert S.resolve_parameter("bulk_modulus") == "fluid.bulk_modulus"
    assert S.resolve_parameter("valve.tau") == "valve.tau"
    assert S.resolve_parameter("friction.FC") == "friction.coulomb_force"
    assert S.resolve_parameter("FS") == "friction.static_force"
    with pytest.raises(AnalysisError, match="ambiguous"):
        S.resolve_parameter("viscous")
    with pytest.raises(AnalysisError, match="unknown"):
        S.resolve_parameter("valve.colour")
    with pytest.raises(AnalysisError):
        S.parse_parameters("tau,valve.tau")
    with pytest.raises(AnalysisError):
        S.MetricSpec.parse("position")
    with pytest.raises(AnalysisError):
        S.MetricSpec.parse("position:wobble")


def test_elasticities_of_a_power_law() -> None:
    # M = 3 x^2 y^0.5 / z^0 : E_x = 2, E_y = 0.5 (central differences of 5 %), E_z = 0
    def model(p: np.ndarray) -> float:
        return 3.0 * p[0] ** 2 * p[1] ** 0.5

    res = S.one_at_a_time(model, ["x", "y", "z"], np.array([2.0, 4.0, 1.0]), delta=0.05)
    expected_y = (1.05 ** 0.5 - 0.95 ** 0.5) / 0.1
    np.testing.assert_allclose(res.elasticity, [2.0, expected_y, 0.0], atol=1e-12)


def linear_model(p: np.ndarray) -> float:
    return 10.0 * p[0] + 1.0 * p[1] + 0.0 * p[2]


@pytest.mark.parametrize("backend", ["default", "built-in"])
def test_morris_ranks_a_linear_function(backend: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # elementary effects of a linear function are its coefficients times the sampled
    # width (2 x 20 % of the nominal): mu* = (4, 0.8, 0), sigma = 0
    if backend == "built-in":
        monkeypatch.setitem(sys.modules, "SALib.analyze", None)
    res = S.morris(linear_model, ["a", "b", "c"], np.array([1.0, 2.0, 3.0]), spread=0.2)
    if backend == "built-in":
        assert res.backend == "built-in"
    np.testing.assert_allclose(res.measures["mu_star"], [4.0, 0.8, 0.0], atol=1e-9)
    np.testing.assert_allclose(res.measures["sigma"], 0.0, atol=1e-9)
    assert res.ranking() == ["a", "b", "c"]


def test_sobol_indices_of_an_additive_function() -> None:
    pytest.importorskip("SALib")
    # f = x1 + 2 x2, x uniform of equal widths: S1 = ST = (1, 4)/5
    res = S.sobol(lambda p: p[0] + 2.0 * p[1], ["x1", "x2"], np.array([1.0, 1.0]),
                  samples=512)
    np.testing.assert_allclose(res.measures["S1"], [0.2, 0.8], atol=0.05)
    np.testing.assert_allclose(res.measures["ST"], [0.2, 0.8], atol=0.05)
    assert res.ranking() == ["x2", "x1"]


def test_spool_rise_time_depends_on_tau_alone(tmp_path: Path) -> None:
    # Eq. 2.127: the spool's 10-90 % rise is tau ln 9: elasticity 1 to tau, 0 to the oil
    from hydrobench.config.scenario import load_scenario

    sc = load_scenario(short_step_scenario(tmp_path))
    keys = ["valve.tau", "fluid.bulk_modulus", "friction.coulomb_force"]
    nominal = np.array([S.get_parameter(sc.bench, k) for k in keys])
    model = S.scenario_model(sc, keys, S.MetricSpec.parse("spool:rise_time"))
    res = S.one_at_a_time(model, keys, nominal)
    assert res.metric_nominal == pytest.approx(nominal[0] * math.log(9.0), rel=0.01)
    np.testing.assert_allclose(res.elasticity, [1.0, 0.0, 0.0], atol=0.01)


def test_sensitivity_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # steady retraction speed: set by the valve flow, slowed by the Coulomb friction,
    # independent of the oil's compressibility
    from hydrobench.cli import control as cli_control

    parser = argparse.ArgumentParser()
    cli_control.register(parser.add_subparsers(dest="command", required=True))
    png = tmp_path / "tornado.png"
    args = parser.parse_args([
        "sensitivity", str(short_step_scenario(tmp_path)), "--params",
        "valve.nominal_flow,bulk_modulus,friction.FC", "--metric", "velocity:final",
        "--trajectories", "4", "--json", "--plot", str(png)])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    e = {p["key"]: p["elasticity"] for p in data["parameters"]}
    assert e["valve.nominal_flow"] == pytest.approx(1.0, abs=0.1)
    assert abs(e["fluid.bulk_modulus"]) < 1e-3
    assert e["friction.coulomb_force"] < 0.0
    assert data["ranking_oat"][0] == "valve.nominal_flow"
    assert data["global"]["ranking"][0] == "valve.nominal_flow"
    assert png.stat().st_size > 1000
