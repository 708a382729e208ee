"""Semi-empirical models (chapter 2.16): identification of C1, C2 and Cdyna, the CLI."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrobench.circuits import relief_valve, semi_empirical_relief
from hydrobench.circuits.base import input_table
from hydrobench.cli import valves as cli_valves
from hydrobench.config.components import shipped
from hydrobench.model.components import semi_empirical as se
from hydrobench.model.errors import HydrobenchError

BAR = 1e5
LPM = 1e-3 / 60.0
CHAPTER_POINTS = [(90 * BAR, 10 * LPM), (105 * BAR, 40 * LPM)]


def _two_digits_cut(value: float) -> float:
    """The value cut (not rounded) to two significant digits, as the chapter prints them."""
    exponent = math.floor(math.log10(abs(value)))
    return math.copysign(math.floor(abs(value) / 10 ** (exponent - 1)) * 10 ** (exponent - 1),
                         value)


def test_chapter_example_c1_c2() -> None:
    c1, c2 = se.identify_static(CHAPTER_POINTS, 80 * BAR)
    # by hand: (p - pref)/Q = C1/sqrt(p) + C2 sqrt(p) at both points, sqrt(90 bar) = 3000
    #   C1/3000 + 3000 C2 = 6.0e9,  C1/3240.37 + 3240.37 C2 = 3.75e9
    a = np.array([[1 / 3000.0, 3000.0], [1 / math.sqrt(105e5), math.sqrt(105e5)]])
    by_hand = np.linalg.solve(a, [1e6 / (10 * LPM), 25e5 / (40 * LPM)])
    assert (c1, c2) == pytest.approx(tuple(by_hand), rel=1e-9)
    # the chapter's C1 = 5.3e13 and C2 = 3.8e6 (minus sign lost): both cut to two digits
    assert _two_digits_cut(c1) == pytest.approx(5.3e13)
    assert _two_digits_cut(c2) == pytest.approx(-3.8e6)
    # rounded to two digits they read 5.3e13 and -3.9e6
    assert float(f"{c1:.2g}") == 5.3e13
    assert float(f"{c2:.2g}") == -3.9e6
    # and Eq. 2.135 passes back through both points
    for p1, q1 in CHAPTER_POINTS:
        assert se.static_flow(p1, 80 * BAR, c1, c2) == pytest.approx(q1, rel=1e-12)


def test_identification_recovers_the_spool_valves_own_constants() -> None:
    # For the spool valve of Eq. 2.67 and 2.72 at rest, K = Q1/sqrt(p1) obeys
    # (C1 + C2 p1) K = p1 - p_crack with C1 = kj / (A Cd pi D sqrt(2/rho)) and
    # C2 = 2 cos(theta) / (A sqrt(2/rho)): the semi-empirical form is exact for it.
    v = shipped(relief_valve.FILES[relief_valve.SPOOL])["valve"]
    d, cd, rho = v["spool_diameter"], v["discharge_coefficient"], v["density"]
    area, root = math.pi * d * d / 4, math.sqrt(2 / rho)
    c1_true = v["spring_rate"] / (area * cd * math.pi * d * root)
    c2_true = 2 * math.cos(v["jet_angle"]) / (area * root)
    points = []
    for flow in (10 * LPM, 40 * LPM):
        held = relief_valve.build(relief_valve.SPOOL, shipped("relief_valve_spool"),
                                  input_table([(0.0, [flow]), (1.0, [flow])]))
        points.append((float(held.offline(1.0, 2)["p1"][-1]), flow))
    c1, c2 = se.identify_static(points, v["setting"])
    assert c1 == pytest.approx(c1_true, rel=1e-3)
    assert c2 == pytest.approx(c2_true, rel=1e-3)


def test_cdyna_recovered_from_a_synthetic_step_response() -> None:
    values = semi_empirical_relief.with_static(shipped("semi_empirical_relief"))
    valve, rig = values["valve"], values["test_circuit"]
    pref, c1, c2, k_max = (valve["reference_pressure"], valve["c1"], valve["c2"],
                           valve["max_k"])
    be, volume = rig["bulk_modulus"], rig["volume"]
    cdyna_true = 2.0e11
    q0, q1, ts = 10 * LPM, 30 * LPM, 5e-3

    # the measurement: Eq. 2.61 and 2.134 written out here, from rest at q0
    def test_system(t: float, z: np.ndarray) -> list[float]:
        p1, k = z
        q_in = q1 if t >= ts else q0
        dk = (p1 - pref - (c1 + c2 * p1) * k) / cdyna_true
        return [be / volume * (q_in - k * math.sqrt(p1)), dk]

    p_start = 90 * BAR  # the chapter's point: Q1 = 10 l/min at 90 bar
    times = np.linspace(0.0, 0.1, 401)
    z0 = [p_start, q0 / math.sqrt(p_start)]
    first = solve_ivp(test_system, (0.0, ts), z0, method="LSODA", rtol=1e-10, atol=[1e-3, 1e-16],
                      t_eval=times[times < ts])
    second = solve_ivp(test_system, (ts, 0.1), first.y[:, -1] if first.y.size else z0,
                       method="LSODA", rtol=1e-10, atol=[1e-3, 1e-16], t_eval=times[times >= ts])
    measured = np.concatenate((first.y[0], second.y[0]))
    assert np.all(second.y[1] < k_max)  # the test stays away from the K_max stop
    noise = np.random.default_rng(6).normal(0.0, 0.02 * BAR, measured.size)
    inputs = input_table([(0.0, [q0]), (ts, [q0]), (ts, [q1]), (0.1, [q1])])

    def simulate(cdyna: float) -> np.ndarray:
        values["valve"]["cdyna"] = cdyna
        circuit = semi_empirical_relief.build(values, inputs)
        return circuit.offline(0.1, times.size, rtol=1e-9)["p1"]

    cdyna, rms = se.fit_cdyna(times, measured + noise, simulate, guess=5e10)
    assert cdyna == pytest.approx(cdyna_true, rel=0.02)
    assert rms < 0.03 * BAR


def test_identification_errors() -> None:
    with pytest.raises(se.IdentificationError, match="two points"):
        se.identify_static(CHAPTER_POINTS[:1], 80 * BAR)
    with pytest.raises(se.IdentificationError, match="not above pref"):
        se.identify_static([(70 * BAR, 10 * LPM), (105 * BAR, 40 * LPM)], 80 * BAR)
    with pytest.raises(se.IdentificationError, match="different pressures"):
        se.identify_static([(90 * BAR, 10 * LPM), (90 * BAR, 20 * LPM)], 80 * BAR)
    with pytest.raises(se.IdentificationError, match="positive"):
        se.identify_static([(90 * BAR, 0.0), (105 * BAR, 40 * LPM)], 80 * BAR)
    with pytest.raises(se.IdentificationError, match="guess"):
        se.fit_cdyna(np.zeros(3), np.zeros(3), lambda c: np.zeros(3), -1.0)


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="hydrobench")
    cli_valves.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_cli_identify_relief(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["identify-relief", "--point", "90bar,10l/min", "--point", "105bar,40l/min",
            "--pref", "80bar"]
    assert _cli([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["c1"] == pytest.approx(5.309e13, rel=1e-3)
    assert result["c2"] == pytest.approx(-3.899e6, rel=1e-3)
    assert result["valid_below_pa"] == pytest.approx(136.2 * BAR, rel=1e-3)
    assert _cli(argv) == 0
    text = capsys.readouterr().out
    assert "C1 = 5.309e+13" in text and "C2 = -3.899e+06" in text


@pytest.mark.parametrize(("argv", "message"), [
    (["--point", "90bar", "--point", "105bar,40l/min", "--pref", "80bar"], "PRESSURE,FLOW"),
    (["--point", "90 bra,10l/min", "--point", "105bar,40l/min", "--pref", "80bar"], "bra"),
    (["--point", "90bar,10l/min", "--point", "105bar,40l/min", "--pref", "80 l/min"],
     "expected a pressure"),
    (["--point", "70bar,10l/min", "--point", "105bar,40l/min", "--pref", "80bar"],
     "not above pref"),
])
def test_cli_errors_are_hydrobench_errors(argv: list[str], message: str) -> None:
    with pytest.raises(HydrobenchError, match=message):
        _cli(["identify-relief", *argv])


def test_cli_valve_params_shows_datasheet_and_si(capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli(["valve-params", "relief_valve_spool", "--json"]) == 0
    rows = {row["key"]: row for row in json.loads(capsys.readouterr().out)}
    assert rows["valve.spring_rate"]["datasheet"] == "20 N/mm"
    assert float(rows["valve.spring_rate"]["si"]) == 20000.0
    assert rows["valve.setting"]["datasheet"] == "100 bar"
    with pytest.raises(HydrobenchError, match="unknown component"):
        _cli(["valve-params", "no_such_valve"])
