"""Issue 12's synthetic unknown bench, end to end: a crane with a load along the stroke,
a float-centre pressure-compensated valve (compensator spools, hydrobench.model.compensator)
and a counterbalance valve with a damped pilot, recorded at 100 Hz with sensor noise and
quantisation and exported as a TwinCAT Scope CSV with its trailer; imported with the
guessed template (no mapping written by hand); fitted from starting values off by x2 and
x0.5. The hidden values are the test's own numbers, not the code's output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_fit_synthetic import quantised
from test_import_real import RATE, N, write_twincat

from hydrobench.analysis import fit as FT
from hydrobench.analysis.parallel import Workers
from hydrobench.analysis.sensitivity import get_parameter, with_parameters
from hydrobench.config.scenario import load_scenario
from hydrobench.io.template import mapping_template

REPO = Path(__file__).resolve().parents[1]
SCENARIO = f"""bench: ../bench.yaml
circuit: open_loop
duration: {(N - 1) / RATE:g} s
rate: {RATE:g} Hz
output_rate: {RATE:g} Hz
bench_overrides:
  valve: {{centre: float, centre_lap: 1 V, compensator: {{parameters: valve_compensator}}}}
  cylinder:
    initial_position: 250 mm
    load_table:
      position: [0, 100, 200, 300]
      force: [6.5, 7.5, 8.5, 9.3]
      mass: [600, 500, 400, 350]
  friction: {{static_force: 300 N, coulomb_force: 250 N}}
  lines.a.counterbalance.parameters: counterbalance_valve
  lines.a.counterbalance.pilot_orifice: 0.05 mm
  lines.a.counterbalance.pilot_volume: 5 cm^3
  lines.a.line_volume: 0.05 l
  solver.rtol: 1e-8
stimulus: {{kind: steps, initial: 0 V,
            steps: [[1 s, -1.0 V], [4 s, -2.5 V], [7 s, 0 V], [9 s, 2 V], [12 s, 0 V]]}}
"""
"""Lowered at two speeds, held with A and B vented (float centre), lifted, held."""

HIDDEN = {"valve.nominal_flow": 45 / 60000, "cylinder.load_table.scale": 1.25,
          "lines.a.counterbalance.setting": 140e5, "lines.a.counterbalance.pilot_ratio": 5.0}
"""m^3/s, 1, Pa, 1: the unknown bench."""
FACTORS = (2.0, 0.5, 2.0, 0.5)
BOUNDS = {"lines.a.counterbalance.setting": (100e5, 350e5),
          "cylinder.load_table.scale": (0.3, 3.0)}
"""What a user knows: a range for the counterbalance setting and for the load."""
P_ATM = 101325.0


def _scenario(tmp_path: Path):  # noqa: ANN202
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (tmp_path / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / "crane.yaml"
    path.write_text(SCENARIO, encoding="utf-8")
    return load_scenario(path)


def _export(tmp_path: Path, scenario) -> Path:  # noqa: ANN001
    """The hidden bench's run as a PLC scope writes it (bar gauge, mm, V; noise, ADC steps)."""
    from hydrobench.simulation.offline import run

    rec = run(with_parameters(scenario, HIDDEN), method="adaptive", progress=False)
    assert len(rec["time"]) == N
    rng = np.random.default_rng(7)
    bar = {"fPresSupply_bar": "p_supply", "fPresCylA_bar": "p_a", "fPresCylB_bar": "p_b"}
    channels = {name: quantised((rec[sig] - P_ATM) / 1e5, 0.2, 0.05, rng)
                for name, sig in bar.items()}
    channels["fPosCyl_mm"] = quantised(rec["position"] * 1e3, 0.02, 0.01, rng)
    channels["fValve2_V"] = rec["command"]
    csv = tmp_path / "crane_scope.csv"
    write_twincat(csv, channels, tail=("", ""))
    return csv


@pytest.mark.slow
def test_unknown_crane_from_a_twincat_export(tmp_path: Path) -> None:
    from hydrobench.cli.main import main

    scenario = _scenario(tmp_path)
    assert scenario.bench["valve"]["centre"] == "float"
    assert scenario.bench["valve"]["compensator"] is not None
    assert get_parameter(scenario.bench, "cylinder.load_table.scale") == 1.0
    csv = _export(tmp_path, scenario)
    mapping = tmp_path / "crane_map.yaml"
    mapping.write_text(mapping_template(csv), encoding="utf-8")
    bag = tmp_path / "measured"
    assert main(["import", str(csv), "--map", str(mapping), "-o", str(bag), "--quiet"]) == 0

    measured = FT.read_measurement(bag, "cylinder")
    assert {"p_a", "p_b", "position"} <= set(measured.signals)
    keys = list(HIDDEN)
    start = with_parameters(scenario, {k: f * HIDDEN[k]
                                       for k, f in zip(keys, FACTORS, strict=True)})
    # two processes, as `fit --jobs 2` on the 2-core machines this runs on (the same result
    # as serial: test_fit_parallel.py)
    result = FT.fit(start, measured, keys, bounds=BOUNDS, workers=Workers(jobs=2))
    for key, value in zip(keys, result.fitted, strict=True):
        assert value == pytest.approx(HIDDEN[key], rel=0.03), key
    for signal in ("p_a", "p_b", "position"):
        assert result.runs[0].nrmse_after[signal] < 0.01, signal
    assert not result.on_bound
    # no oscillation at rest: held with A and B vented (7..9 s) and after lifting (12.5 s on)
    after, t = result.runs[0].after, measured.time
    for lo, hi in ((7.5, 9.0), (12.5, t[-1])):
        rest = (t >= lo) & (t <= hi)
        assert np.ptp(after["p_b"][rest]) < 2e5, (lo, hi)
        assert np.ptp(after["position"][rest]) < 1e-3, (lo, hi)
    # the setting and the pilot ratio set the lowering pilot pressure nearly as one
    assert any(keys[2] in w and keys[3] in w for w in result.warnings)
