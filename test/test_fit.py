"""Parameter fit: known parameters recovered from a noisy synthetic measurement."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import fit as FT

REPO = Path(__file__).resolve().parents[1]
TRUE = {"valve.tau": 0.006, "fluid.bulk_modulus": 1.3e9, "friction.coulomb_force": 400.0}
NOISE = {"p_a": 0.3e5, "p_b": 0.3e5, "position": 2e-5}
"""Pa, Pa, m: 0.3 bar and 20 um of white noise, a good transducer's."""


def scenario_file(tmp_path: Path) -> Path:
    """1 s open loop: -2 V at 0.1 s, 0 V at 0.6 s (retract, stop), the shipped bench."""
    path = tmp_path / "measured.yaml"
    path.write_text(
        "bench: ../bench.yaml\ncircuit: open_loop\nduration: 1 s\n"
        "stimulus: {kind: steps, initial: 0 V, steps: [[0.1 s, -2 V], [0.6 s, 0 V]]}\n",
        encoding="utf-8")
    (tmp_path / "../bench.yaml").resolve().write_text(
        (REPO / "config" / "bench.yaml").read_text(encoding="utf-8"), encoding="utf-8")
    return path


def synthetic_bag(tmp_path: Path, scenario) -> Path:  # noqa: ANN001
    """The run with the TRUE parameters, NOISE added to the recorded sensors, as a bag."""
    from hydrobench.analysis.sensitivity import with_parameters
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_sample
    from hydrobench.simulation.offline import run

    truth = with_parameters(scenario, TRUE)
    rng = np.random.default_rng(7)
    bag = tmp_path / "measured_bag"
    with BagWriter(bag) as writer:
        def sink(t_ns: int, sample, setpoint) -> None:  # noqa: ANN001
            noisy = dataclasses.replace(sample, **{k: getattr(sample, k) + rng.normal(0.0, s)
                                                   for k, s in NOISE.items()})
            write_sample(writer, t_ns, noisy, "cylinder", setpoint)

        run(truth, sink=sink, progress=False)
    return bag


@pytest.fixture(scope="module")
def measured(tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    from hydrobench.config.scenario import load_scenario

    folder = tmp_path_factory.mktemp("fit") / "scenarios"
    folder.mkdir()
    path = scenario_file(folder)
    sc = load_scenario(path)
    return path, sc, synthetic_bag(folder, sc)


def test_fit_recovers_the_parameters(measured) -> None:  # noqa: ANN001
    _, sc, bag = measured
    measurement = FT.read_measurement(bag, "cylinder")
    keys = list(TRUE)
    res = FT.fit(sc, measurement, keys)
    assert res.success
    for key, value, std in zip(keys, res.fitted, res.std, strict=True):
        assert value == pytest.approx(TRUE[key], rel=0.02), key
        assert abs(value - TRUE[key]) < 4.0 * std, key      # the stated uncertainty holds
        assert std < 0.01 * value, key
    for s, sigma in NOISE.items():
        assert res.noise[s] == pytest.approx(sigma, rel=0.2)          # estimated from data
        assert res.rms_after[s] == pytest.approx(sigma, rel=0.15)     # left: the noise
        assert res.rms_before[s] > 1.5 * res.rms_after[s]


def test_fit_command_writes_the_fitted_bench(measured, tmp_path: Path,  # noqa: ANN001
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from hydrobench.cli import fit as cli_fit
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    path, _, bag = measured
    parser = argparse.ArgumentParser()
    cli_fit.register(parser.add_subparsers(dest="command", required=True))
    out, png = tmp_path / "fitted_bench.yaml", tmp_path / "fit.png"
    args = parser.parse_args([
        "fit", str(path), "--to", str(bag), "--params", "valve.tau,bulk_modulus",
        "--bounds", "valve.tau=0.001:0.02", "--signals", "p_a,p_b", "--json",
        "--write", str(out), "--plot", str(png)])
    assert args.func(args) == 0
    data = json.loads(capsys.readouterr().out)
    fitted = {p["key"]: p["fitted"] for p in data["parameters"]}
    bench = load(out, BENCH)
    assert bench["valve"]["tau"] == pytest.approx(fitted["valve.tau"], rel=1e-8)
    assert bench["fluid"]["bulk_modulus"] == pytest.approx(fitted["fluid.bulk_modulus"],
                                                           rel=1e-8)
    assert bench["cylinder"]["bore"] == pytest.approx(0.04)
    assert png.stat().st_size > 1000


def test_bad_fit_requests() -> None:
    with pytest.raises(AnalysisError):
        FT.parse_bounds("valve.tau=0.01", ["valve.tau"])
    with pytest.raises(AnalysisError):
        FT.parse_bounds("valve.tau=0.02:0.01", ["valve.tau"])
    with pytest.raises(AnalysisError, match="not fitted"):
        FT.parse_bounds("fluid.bulk_modulus=1e8:1e10", ["valve.tau"])
