"""Each kind of bad configuration stops with one clear message: file, key, problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrobench.cli.main import main

REPO = Path(__file__).resolve().parents[1]
GOOD_SCENARIO = """\
bench: bench.yaml
circuit: open_loop
duration: 1 s
stimulus: {kind: steps, initial: 0 V, steps: [[0.5 s, -2 V]]}
"""


def _run(tmp_path: Path, bench: str, scenario: str = GOOD_SCENARIO,
         capsys: pytest.CaptureFixture[str] | None = None) -> tuple[int, str]:
    (tmp_path / "bench.yaml").write_text(bench)
    (tmp_path / "scenario.yaml").write_text(scenario)
    code = main(["simulate", str(tmp_path / "scenario.yaml"), "-o", str(tmp_path / "bag"),
                 "--quiet"])
    err = capsys.readouterr().err if capsys else ""
    return code, err


CASES = [
    ("unknown key", "cylinder:\n  bor: 40 mm\n", "bench.yaml", "cylinder.bor", "unknown"),
    ("wrong unit", "cylinder:\n  bore: 40 bar\n", "bench.yaml", "cylinder.bore", "pressure"),
    ("negative volume", "cylinder:\n  dead_volume_a: -5 cm^3\n", "bench.yaml",
     "cylinder.dead_volume_a", "greater than"),
    ("rod not below bore", "cylinder:\n  bore: 40 mm\n  rod: 40 mm\n", "bench.yaml",
     "cylinder.rod", "smaller than bore"),
    ("tau zero", "valve:\n  tau: 0 ms\n", "bench.yaml", "valve.tau", "greater than"),
    ("not a number", "valve:\n  nominal_flow: lots\n", "bench.yaml", "valve.nominal_flow", ""),
    ("bad choice", "friction:\n  model: coulomb\n", "bench.yaml", "friction.model",
     "stribeck"),
    ("yaml syntax", "valve:\n  tau: [1\n", "bench.yaml", "line", "YAML"),
    ("edge geometry without its angle",
     "valve:\n  edges:\n    pa:\n      geometry: {shape: triangular, max_opening: 2 mm}\n",
     "bench.yaml", "valve.edges.pa.geometry.shape", "triangular grooves need their angle"),
]


@pytest.mark.parametrize(("label", "bench", "file", "key", "problem"), CASES,
                         ids=[c[0] for c in CASES])
def test_bad_bench_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], label: str,
                        bench: str, file: str, key: str, problem: str) -> None:
    code, err = _run(tmp_path, bench, capsys=capsys)
    assert code == 2, label
    assert "Traceback" not in err
    assert err.startswith("hydrobench: error: ")
    assert str(tmp_path / file) in err
    assert key in err
    assert problem in err
    assert not (tmp_path / "bag").exists() or not any((tmp_path / "bag").iterdir())


SCENARIO_CASES = [
    ("missing duration", GOOD_SCENARIO.replace("duration: 1 s\n", ""), "duration", "missing"),
    ("bad stimulus value", GOOD_SCENARIO.replace("-2 V", "-2 bar"), "stimulus.steps[0]",
     "voltage"),
    ("missing bench", GOOD_SCENARIO.replace("bench.yaml", "nowhere.yaml"), "nowhere.yaml", ""),
    ("override of a wrong key", GOOD_SCENARIO + "bench_overrides: {valve: {taux: 3 ms}}\n",
     "valve.taux", "unknown"),
    ("servo without gains", GOOD_SCENARIO.replace("open_loop", "position_servo")
     .replace("0 V", "150 mm").replace("-2 V", "200 mm"), "controller", "kp"),
]


@pytest.mark.parametrize(("label", "scenario", "key", "problem"), SCENARIO_CASES,
                         ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_file(tmp_path: Path, capsys: pytest.CaptureFixture[str], label: str,
                           scenario: str, key: str, problem: str) -> None:
    code, err = _run(tmp_path, "fluid: {}\n", scenario, capsys=capsys)
    assert code == 2, label
    assert "Traceback" not in err
    assert key in err
    assert problem in err
    if label != "missing bench":
        assert str(tmp_path / "scenario.yaml") in err


def test_good_files_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _run(tmp_path, "fluid: {}\n", capsys=capsys)
    assert code == 0, err
    assert (tmp_path / "bag" / "metadata.yaml").exists()
