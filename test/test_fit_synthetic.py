"""Fit of a synthetic unknown bench: hidden parameters recovered from measured-like records.

The records are runs of the model with hidden parameter values, sampled at 100 Hz (the
plant at a 100 Hz PLC's rate, so the command is held as the replay holds it), with white
sensor noise and quantisation (and, where said, outliers). The fit starts from values off
by x0.5 and x2. Expected: the hidden values (known, not the code's output), NRMSE < 1 %,
the non-identifiable parameters flagged.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis import fit as FT
from hydrobench.analysis.sensitivity import get_parameter, with_parameters

REPO = Path(__file__).resolve().parents[1]
CRANE = """bench: ../bench.yaml
circuit: open_loop
duration: {duration} s
rate: 100 Hz
output_rate: 100 Hz
bench_overrides:
  cylinder.initial_position: 250 mm
  lines.a.counterbalance.parameters: counterbalance_valve
  solver.rtol: 1e-8
stimulus: {{kind: steps, initial: 0 V, steps: {steps}}}
"""
"""A load held by a counterbalance valve in line A, lowered at two speeds (onto the end
stop), held, lifted."""
STEPS = "[[1 s, -1.0 V], [4 s, -2.5 V], [7 s, 0 V], [9 s, 2 V], [12 s, 0 V]]"
HIDDEN = {"valve.nominal_flow": 45 / 60000, "cylinder.load_force": 11000.0,
          "lines.a.counterbalance.setting": 140e5, "lines.a.counterbalance.pilot_ratio": 5.0}
"""m^3/s, N, Pa, 1: the unknown bench."""
FACTORS = (2.0, 0.5, 2.0, 0.5)
BOUNDS = {"lines.a.counterbalance.setting": (100e5, 350e5),
          "cylinder.load_force": (2000.0, 20000.0)}
"""N, Pa: a range for the counterbalance setting, as a user knows it."""


def quantised(x: np.ndarray, sd: float, lsb: float, rng: np.random.Generator) -> np.ndarray:
    """A sensor's reading: white noise of ``sd`` and an ADC step of ``lsb``."""
    return np.round((x + rng.normal(0.0, sd, len(x))) / lsb) * lsb


def crane(tmp_path: Path, duration: float = 15.0, steps: str = STEPS):  # noqa: ANN201
    from hydrobench.config.scenario import load_scenario

    folder = tmp_path / "scenarios"
    folder.mkdir(exist_ok=True)
    (tmp_path / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / "crane.yaml"
    path.write_text(CRANE.format(duration=duration, steps=steps), encoding="utf-8")
    return load_scenario(path)


def record(scenario, hidden: dict[str, float], seed: int, signals: dict[str, tuple]):  # noqa: ANN001, ANN201
    """The measured-like record of ``scenario`` with the ``hidden`` values."""
    from hydrobench.simulation.offline import run

    rec = run(with_parameters(scenario, hidden), method="adaptive", progress=False)
    rng = np.random.default_rng(seed)
    data = {s: quantised(rec[s], sd, lsb, rng) for s, (sd, lsb) in signals.items()}
    return FT.Measurement(rec["time"], rec["command"], data, f"{scenario.name}_{seed}")


SENSORS = {"p_a": (0.2e5, 0.05e5), "p_b": (0.2e5, 0.05e5), "position": (2e-5, 1e-5)}
"""sd, lsb: 0.2 bar on a 0.05 bar ADC step, 20 um on 10 um."""


@pytest.mark.slow
def test_crane_with_counterbalance_valve_is_recovered(tmp_path: Path) -> None:
    sc = crane(tmp_path)
    measured = record(sc, HIDDEN, 1, SENSORS)
    keys = list(HIDDEN)
    start = with_parameters(sc, {k: f * HIDDEN[k] for k, f in zip(keys, FACTORS, strict=True)})
    res = FT.fit(start, measured, keys, bounds=BOUNDS)
    for key, value in zip(keys, res.fitted, strict=True):
        assert value == pytest.approx(HIDDEN[key], rel=0.03), key
    for s in ("p_a", "p_b", "position"):
        assert res.runs[0].nrmse_after[s] < 0.01, s
        assert res.runs[0].nrmse_before[s] > 0.05, s
    assert not res.on_bound
    # (setting - pA) / ratio sets the lowering pilot pressure: the two nearly one combination
    assert any(keys[2] in w and keys[3] in w for w in res.warnings)


SHORT = "[[0.5 s, -1 V], [2.5 s, 0 V]]"


def test_a_pair_the_records_cannot_separate_is_flagged(tmp_path: Path) -> None:
    """Nominal flow and nominal pressure drop enter the model only as K10 = q / sqrt(dp)
    (the slides' 'K values from data sheet'): one combination, which the fit recovers."""
    sc = crane(tmp_path, 3.5, SHORT)
    hidden = {"cylinder.load_force": 11000.0}
    measured = record(sc, hidden, 3, SENSORS)
    start = with_parameters(sc, hidden)
    keys = ["valve.nominal_flow", "valve.nominal_pressure_drop"]
    start = with_parameters(start, {keys[0]: 2 * 40 / 60000, keys[1]: 0.5 * 35e5})
    res = FT.fit(start, measured, keys, window=(0.4, 3.5))
    k10 = res.fitted[0] / np.sqrt(res.fitted[1])
    assert k10 == pytest.approx(40 / 60000 / np.sqrt(35e5), rel=0.03)
    assert any(keys[0] in w and keys[1] in w and "cannot be told apart" in w
               for w in res.warnings)
    assert res.runs[0].mask.sum() == pytest.approx(311, abs=1)      # 0.4 .. 3.5 s at 100 Hz
    assert res.runs[0].nrmse_after["position"] < 0.01


def test_a_robust_loss_ignores_outliers(tmp_path: Path) -> None:
    """Ten 30 bar spikes in p_a (3 % of the samples): soft_l1 keeps the load within 0.1 %,
    five times closer than the linear loss, which the spikes pull."""
    sc = crane(tmp_path, 3.5, SHORT)
    measured = record(sc, {"cylinder.load_force": 11000.0}, 3, SENSORS)
    spikes = np.random.default_rng(2).choice(len(measured.time), 10, replace=False)
    measured.signals["p_a"][spikes] += 30e5
    start = with_parameters(sc, {"cylinder.load_force": 5500.0})
    errors = {}
    for loss in ("soft_l1", "linear"):
        res = FT.fit(start, measured, ["cylinder.load_force"], loss=loss)
        errors[loss] = abs(res.fitted[0] / 11000.0 - 1.0)
    assert errors["soft_l1"] < 1e-3
    assert errors["soft_l1"] < errors["linear"] / 5


def test_a_parameter_on_its_bound_is_flagged(tmp_path: Path) -> None:
    sc = crane(tmp_path, 3.5, SHORT)
    measured = record(sc, {"cylinder.load_force": 11000.0}, 4, SENSORS)
    res = FT.fit(with_parameters(sc, {"cylinder.load_force": 6000.0}), measured,
                 ["cylinder.load_force"], bounds={"cylinder.load_force": (2000.0, 8000.0)})
    assert res.fitted[0] == pytest.approx(8000.0, rel=1e-3)
    assert res.on_bound == ["cylinder.load_force"]
    assert any("upper bound" in w for w in res.warnings)


@pytest.mark.slow
def test_per_edge_leakage_from_two_valve_ramps() -> None:
    """The course's valve benchmark (config/scenarios/valve_ramp.yaml: -10 V to 10 V in 20 s,
    ports held) measured with four flow meters, at 50/50 bar and at 20/80 bar. The four
    flows obey q_a + q_b = q_supply - q_tank and every edge's leak carries the same weight
    (1 - |U|/10 V) along the ramp, so one ramp leaves one combination of the four K0 open;
    the second pressure pair closes it."""
    from hydrobench.config.scenario import load_scenario

    sc = dataclasses.replace(load_scenario(REPO / "config" / "scenarios" / "valve_ramp.yaml"),
                             rate=100.0)
    k0 = get_parameter(sc.bench, "valve.edges.pa.k_zero")
    keys = [f"valve.edges.{e}.k_zero" for e in ("pa", "pb", "at", "bt")]
    hidden = dict(zip(keys, (1.4 * k0, 0.8 * k0, 1.2 * k0, 0.7 * k0), strict=True))
    flow = (0.02 / 60000, 0.01 / 60000)                      # 0.02 l/min on 0.01 l/min steps
    meters = {q: flow for q in ("q_a", "q_b", "q_supply", "q_tank")}
    second = dataclasses.replace(sc, valve_test={"pressure_a": 20e5, "pressure_b": 80e5})
    records = [dataclasses.replace(record(s, {**hidden, "solver.rtol": 1e-8}, seed, meters),
                                   scenario=s) for s, seed in ((sc, 5), (second, 6))]
    start = {k: f * hidden[k] for k, f in zip(keys, (0.5, 2.0, 0.5, 2.0), strict=True)}
    res = FT.fit(with_parameters(sc, start), records, keys)
    for key, value in zip(keys, res.fitted, strict=True):
        assert value == pytest.approx(hidden[key], rel=0.03), key
    assert not res.warnings
    for run in res.runs:
        assert max(run.nrmse_after.values()) < 0.01
