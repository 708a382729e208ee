"""Step metrics and Ziegler-Nichols tuning: first on plants with known answers, then the bench."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import tuning as T
from hydrobench.analysis.metrics import all_step_metrics, find_steps, step_metrics
from hydrobench.control.pid import PIDGains

SCENARIOS = Path(__file__).resolve().parents[1] / "config" / "scenarios"
WIDE = PIDGains(output_min=-1e6, output_max=1e6)


def scenario(name: str):  # noqa: ANN201
    from hydrobench.config.scenario import load_scenario

    return load_scenario(SCENARIOS / f"{name}.yaml")


# --- metrics against analytic step responses --------------------------------------------


def test_first_order_step_metrics_are_the_analytic_ones() -> None:
    # y = 1 - exp(-t/tau): rise 10-90 % = tau ln 9, 2 % settling = tau ln 50, no overshoot,
    # IAE = tau, ISE = tau/2, ITAE = tau^2 (horizon 30 tau: tails below 1e-12).
    tau = 0.2
    t = np.linspace(0.0, 30 * tau, 300001)
    y = 1.0 - np.exp(-t / tau)
    u = 2.0 * np.exp(-t / tau)
    m = step_metrics(t, y, np.ones_like(t), u, start=0.0)
    assert m.rise_time == pytest.approx(tau * math.log(9.0), rel=1e-5)
    assert m.settling_time == pytest.approx(tau * math.log(50.0), rel=1e-5)
    assert m.overshoot == pytest.approx(0.0, abs=1e-6)
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-9)
    assert m.iae == pytest.approx(tau, rel=1e-6)
    assert m.ise == pytest.approx(tau / 2.0, rel=1e-6)
    assert m.itae == pytest.approx(tau ** 2, rel=1e-6)
    assert m.peak_command == pytest.approx(2.0)


def test_second_order_overshoot_is_the_analytic_one() -> None:
    # underdamped unit step: overshoot exp(-pi zeta/sqrt(1 - zeta^2)), peak at pi/w_d
    zeta, wn = 0.3, 10.0
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    t = np.linspace(0.0, 6.0, 60001)
    y = 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2)
                                        * np.sin(wd * t))
    m = step_metrics(t + 1.0, y, target=1.0, start=1.0)
    assert m.overshoot == pytest.approx(100.0 * math.exp(-math.pi * zeta / math.sqrt(
        1 - zeta ** 2)), rel=1e-4)
    # settling into +-2 %: the envelope bound is 4/(zeta wn) = 1.33 s; the true time is
    # within one half period of it and below it
    assert 4.0 / (zeta * wn) - math.pi / wd < m.settling_time < 4.0 / (zeta * wn)


def test_steps_of_a_setpoint_are_found_and_measured_each() -> None:
    t = np.arange(0.0, 3.0, 0.001)
    r = np.where(t < 1.0, 0.0, np.where(t < 2.0, 1.0, 0.5))
    y = np.where(t < 1.0, 0.0, np.where(t < 2.0, 1.0 - np.exp(-(t - 1.0) / 0.05),
                                        0.5 + 0.5 * np.exp(-(t - 2.0) / 0.05)))
    assert find_steps(t, r) == [1000, 2000]
    first, second = all_step_metrics(t, y, r)
    assert first.target == 1.0 and second.target == 0.5
    assert first.rise_time == pytest.approx(0.05 * math.log(9.0), rel=2e-2)
    assert second.rise_time == pytest.approx(0.05 * math.log(9.0), rel=2e-2)
    with pytest.raises(AnalysisError):
        all_step_metrics(t, y, np.zeros_like(t))


# --- rules --------------------------------------------------------------------------------


def test_ziegler_nichols_tables() -> None:
    assert T.zn_ultimate(8.0, 4.0, "P") == (4.0, math.inf, 0.0)
    assert T.zn_ultimate(8.0, 4.0, "PI") == pytest.approx((3.6, 4.0 / 1.2, 0.0))
    assert T.zn_ultimate(8.0, 4.0, "pid") == pytest.approx((4.8, 2.0, 0.5))
    assert T.zn_reaction(0.5, 2.0, "P") == (2.0, math.inf, 0.0)
    assert T.zn_reaction(0.5, 2.0, "PI") == pytest.approx((1.8, 6.0, 0.0))
    assert T.zn_reaction(0.5, 2.0, "PID") == pytest.approx((2.4, 4.0, 1.0))
    g = T.parallel_gains(4.8, 2.0, 0.5, PIDGains(output_max=5.0))
    assert (g.kp, g.ki, g.kd, g.derivative_filter, g.output_max) == pytest.approx(
        (4.8, 2.4, 2.4, 0.05, 5.0))
    with pytest.raises(AnalysisError):
        T.zn_ultimate(8.0, 4.0, "PD")


# --- the third-order lag 1/(s+1)^3: Ku = 8, Tu = 2 pi/sqrt(3) -----------------------------


KU, TU = 8.0, 2.0 * math.pi / math.sqrt(3.0)


def test_ultimate_gain_of_the_third_order_lag() -> None:
    # sampled at 2 ms, the hold's half-period delay lowers Ku by about 0.3 %
    loop = T.lag_loop(period=2e-3)
    res = T.ultimate_gain(loop, 2e-3, 30.0, 1.0, base=WIDE)
    assert res.ku == pytest.approx(KU, rel=0.02)
    assert res.tu == pytest.approx(TU, rel=0.02)
    assert "Brent" in res.detection


def test_relay_estimate_of_the_third_order_lag() -> None:
    # The describing function neglects the harmonics: a few % off for this plant.
    loop = T.lag_loop(period=2e-3)
    res = T.relay_feedback(loop, 40.0, 0.5, bias=1.0)
    assert res.ku == pytest.approx(KU, rel=0.05)
    assert res.tu == pytest.approx(TU, rel=0.03)


def test_reaction_curve_of_the_third_order_lag() -> None:
    # y = 1 - e^-t (1 + t + t^2/2): steepest at t = 2, slope 2 e^-2, y(2) = 1 - 5 e^-2, so
    # L = (9 - e^2)/2 and T = e^2/2; K = 1.
    res = T.reaction_curve(T.lag_step(period=1e-3)(1.0, 30.0), 1.0)
    assert res.dead_time == pytest.approx((9.0 - math.e ** 2) / 2.0, rel=1e-3)
    assert res.time_constant == pytest.approx(math.e ** 2 / 2.0, rel=1e-3)
    assert res.gain == pytest.approx(1.0, rel=1e-6)
    assert not res.integrating


def test_zn_gains_stabilise_the_third_order_lag() -> None:
    kp, ti, td = T.zn_ultimate(KU, TU, "PID")
    loop = T.lag_loop(period=2e-3)
    from hydrobench.control.pid import PID

    resp = loop(PID(T.parallel_gains(kp, ti, td, WIDE), 2e-3), 30.0)
    m = step_metrics(resp.time, resp.output, resp.setpoint, start=0.0)
    assert m.steady_state_error == pytest.approx(0.0, abs=1e-3)
    assert 10.0 < m.overshoot < 70.0     # ZN's quarter-decay character


# --- the bench servos ---------------------------------------------------------------------


def test_motor_position_servo_ultimate_gain_matches_its_linear_model() -> None:
    # The motor has no Coulomb friction, so its small-signal Ku, Tu must agree with the
    # linearised bench (phase crossover of the loop with the sampling's h/2 delay).
    from scipy.optimize import brentq

    from hydrobench.analysis.linear import linearize

    sc = scenario("motor_position_servo")
    h = 1.0 / sc.rate
    model = linearize(sc.bench, 0.0, outputs=("position",))

    def loop_gain(f: float) -> complex:
        return model.frequency_response("position", np.array([f]))[0] * np.exp(
            -1j * math.pi * f * h)

    f180 = brentq(lambda f: np.angle(loop_gain(f) * -1.0), 5.0, 15.0)
    ku_lin, tu_lin = 1.0 / abs(loop_gain(f180)), 1.0 / f180
    res = T.ultimate_gain(T.bench_loop(sc, step=0.1 * 4.0 * math.pi), h, 2.0, 2.0)
    assert res.ku == pytest.approx(ku_lin, rel=0.05)
    assert res.tu == pytest.approx(tu_lin, rel=0.03)


@pytest.mark.parametrize("name", ["position_servo", "motor_velocity_servo",
                                  "motor_position_servo"])
def test_zn_pid_on_each_servo(name: str) -> None:
    from hydrobench.analysis.design import tune

    sc = scenario(name)
    result = tune(sc, "ultimate", "PID", duration=1.5)
    assert result["ku"] > 0.0 and result["tu"] > 0.0
    gains = result["_gains"]
    assert gains.ki == pytest.approx(gains.kp / (0.5 * result["tu"]))
    assert gains.kd == pytest.approx(gains.kp * result["tu"] / 8.0)
    relay = T.relay_feedback(T.bench_loop(sc, start=result["operating_point"], step=0.0,
                                          bias=result["bias_command_v"]), 1.5, 0.2,
                             bias=result["bias_command_v"])
    # an independent estimate, at another amplitude of a nonlinear loop: same order
    assert 0.5 < relay.ku / result["ku"] < 2.0
    assert 0.5 < relay.tu / result["tu"] < 2.0


def test_velocity_servo_reaction_curve() -> None:
    from hydrobench.analysis.design import tune

    result = tune(scenario("motor_velocity_servo"), "step", "PI", duration=0.6)
    assert not result["integrating"]
    assert result["dead_time_l"] > 0.0 and result["time_constant_t"] > result["dead_time_l"]
    # K: speed per volt of the motor at 1000 rpm, ~ (40 l/min at 10 V)/(10 cm^3/rev), an
    # upper bound since the valve's pressure drop shares the supply with the motor
    no_load_k = (40e-3 / 60.0 / 10.0) / (10e-6 / (2.0 * math.pi))
    assert 0.2 * no_load_k < result["gain_k"] < 1.2 * no_load_k
    assert result["metrics"]["steady_state_error"] == pytest.approx(0.0, abs=0.5)


def test_tune_writes_a_scenario_that_loads_with_the_gains(tmp_path: Path) -> None:
    from hydrobench.config.scenario import load_scenario
    from hydrobench.config.scenario_file import write_tuned_scenario as write_tuned

    sc = scenario("position_servo")
    gains = T.parallel_gains(1234.5, 0.02, 0.005, sc.controller)
    out = write_tuned(sc, gains, tmp_path / "sub" / "tuned.yaml")
    again = load_scenario(out)
    assert again.controller.kp == pytest.approx(1234.5)
    assert again.controller.ki == pytest.approx(1234.5 / 0.02, rel=1e-6)
    assert again.controller.kd == pytest.approx(1234.5 * 0.005, rel=1e-6)
    assert again.controller.derivative_filter == pytest.approx(0.0005, rel=1e-6)
    assert again.bench == sc.bench


def test_thumb_rules_p_gain_trades_steady_state_error() -> None:
    # P-only velocity servo: e_ss = r/(1 + K Kp) shrinks as Kp grows
    from hydrobench.analysis.design import thumb_rules

    result = thumb_rules(scenario("motor_velocity_servo"), scenario(
        "motor_velocity_servo").controller)
    ess = {r["variant"]: r["steady_state_error"] for r in result["rows"]}
    assert set(ess) == {"-", "Kp x0.5", "Kp x2"}
    assert ess["Kp x0.5"] > ess["-"] > ess["Kp x2"] > 0.0


def _parser() -> argparse.ArgumentParser:
    from hydrobench.cli import control as cli_control

    parser = argparse.ArgumentParser(prog="hydrobench")
    cli_control.register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_step_metrics_command_reads_a_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_sample
    from hydrobench.simulation.offline import run

    sc = scenario("position_servo")
    bag = tmp_path / "servo"
    with BagWriter(bag) as writer:
        recording = run(sc, sink=lambda t, s, r: write_sample(writer, t, s, "cylinder", r))
    args = _parser().parse_args(["step-metrics", str(bag), "--json", "--plot",
                                 str(tmp_path / "steps.png")])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["signal"] == "position" and len(data["steps"]) == 2
    direct = all_step_metrics(recording["time"], recording["position"], recording["setpoint"],
                              recording["command"])
    assert data["steps"][0]["iae"] == pytest.approx(direct[0].iae, rel=1e-9)
    assert data["steps"][1]["target"] == pytest.approx(0.15)
    assert (tmp_path / "steps.png").stat().st_size > 1000


def test_bad_input_raises_project_errors() -> None:
    from hydrobench.analysis.design import tune
    from hydrobench.model.errors import HydrobenchError

    with pytest.raises(HydrobenchError):
        tune(scenario("open_loop_step"), "ultimate", "PID")
    with pytest.raises(HydrobenchError):
        tune(scenario("position_servo"), "bisect", "PID")
    with pytest.raises(HydrobenchError):
        T.reaction_curve(T.lag_step()(0.0, 1.0), 0.0)
