"""``hydrobench calibrate``: the fit of a measured bag and its calibration report."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SCENARIO = """bench: ../bench.yaml
circuit: open_loop
duration: 3.5 s
rate: 100 Hz
output_rate: 100 Hz
bench_overrides:
  cylinder.initial_position: 250 mm
  cylinder.load_force: 5.5 kN
  lines.a.counterbalance.parameters: counterbalance_valve
stimulus: {kind: steps, initial: 0 V, steps: [[0.5 s, -1 V], [2.5 s, 0 V]]}
"""
HIDDEN = {"cylinder.load_force": 11000.0, "lines.a.counterbalance.setting": 140e5}


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(scenario file, bag of the hidden bench with 0.2 bar and 20 um of noise)."""
    from hydrobench.analysis.sensitivity import with_parameters
    from hydrobench.config.scenario import load_scenario
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_sample
    from hydrobench.simulation.offline import run

    root = tmp_path_factory.mktemp("calibrate")
    (root / "scenarios").mkdir()
    (root / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = root / "scenarios" / "lowering.yaml"
    path.write_text(SCENARIO, encoding="utf-8")
    truth = with_parameters(load_scenario(path), {**HIDDEN, "solver.rtol": 1e-8})
    rng = np.random.default_rng(11)
    noise = {"p_a": 0.2e5, "p_b": 0.2e5, "position": 2e-5}
    bag = root / "lowering_bag"
    with BagWriter(bag) as writer:
        def sink(t_ns: int, sample, setpoint) -> None:  # noqa: ANN001
            noisy = dataclasses.replace(sample, **{k: getattr(sample, k) + rng.normal(0.0, s)
                                                   for k, s in noise.items()})
            write_sample(writer, t_ns, noisy, "cylinder", setpoint)

        run(truth, sink=sink, method="adaptive", progress=False)
    return path, bag


@pytest.mark.slow
def test_calibrate_writes_the_report(measured: tuple[Path, Path], tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli.main import main

    path, bag = measured
    report = tmp_path / "report"
    code = main(["calibrate", str(path), "--to", str(bag), "--params",
                 "cylinder.load_force,lines.a.counterbalance.setting", "--bounds",
                 "lines.a.counterbalance.setting=80bar:200bar",
                 "--loss", "huber",
                 "--report", str(report), "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    fitted = {p["key"]: p["fitted"] for p in data["parameters"]}
    for key, value in HIDDEN.items():
        assert fitted[key] == pytest.approx(value, rel=0.03), key
    text = (report / "report.md").read_text()
    assert "| `lines.a.counterbalance.setting` | 130 bar |" in text      # start value
    assert re.search(r"\| `cylinder.load_force` \| 5500 N \| 1[01]\d{3}(\.\d+)? N \|", text)
    rows = re.findall(r"\| `lowering_bag` \| (\w+) \| ([\d.e+-]+) \| ([\d.e+-]+) \|", text)
    assert {r[0] for r in rows} == {"p_a", "p_b", "position"}
    nrmse = {r[0]: (float(r[1]), float(r[2])) for r in rows}           # NRMSE % before, after
    assert nrmse["position"][1] < 1.0 < nrmse["position"][0]
    assert all(after < 0.3 * before for before, after in nrmse.values())
    pngs = sorted(report.glob("*.png"))
    assert len(pngs) == 1 and pngs[0].stat().st_size > 10_000
    assert f"]({pngs[0].name})" in text
    bench = (report / "fitted_bench.yaml").read_text()
    assert "# Bench fitted by `hydrobench fit` to lowering_bag" in bench
    assert re.search(r"setting: 1[34]\d(\.\d+)? bar  # fitted to lowering_bag: \+- ", bench)
    assert json.loads((report / "fit.json").read_text())["loss"] == "huber"


def test_fit_errors_are_one_line(measured: tuple[Path, Path],
                                 capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli.main import main

    path, bag = measured
    for args, message in (
            (["--params", "lines.b.counterbalance.setting"], "there is no lines.b"),
            (["--params", "lines.a.counterbalance.setting", "--bounds",
              "lines.a.counterbalance.setting=80 mm:200bar"], "expected a pressure"),
            (["--params", "valve.colour"], "unknown bench parameter"),
            (["--params", "cylinder.load_force", "--window", "9:3"], "t0 < t1"),
            (["--params", "cylinder.load_force", "--to", f"{bag}@{path.parent}/nowhere.yaml"],
             "nowhere.yaml: file not found")):
        assert main(["fit", str(path), "--to", str(bag), *args]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, args
