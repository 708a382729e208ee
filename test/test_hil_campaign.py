"""HIL campaigns: a grid or Monte Carlo draw of bench keys expands the cases (values in
datasheet units, converted), bad campaign sections are one line naming file and key, the
summary table, CSV and pass/fail plot are written, and the verdicts of a serial run, of
``--jobs 2`` and of a Dask LocalCluster (2 worker processes) are the same."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hydrobench.config.errors import ConfigError
from hydrobench.config.scenario import load_scenario
from hydrobench.hil.spec import load_test_file

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "config" / "scenarios" / "position_servo.yaml"

HEAD = f"""
scenario: {SCENARIO}
mode: lockstep
controller: {{ready_timeout: 30 s}}
cases:
  - name: step
    duration: 0.5 s
    setpoint: {{kind: steps, initial: 150 mm, steps: [[0.1 s, 180 mm]]}}
    criteria: {{overshoot: 2 %, settling_time: 0.26 s, steady_state_error: 1 mm}}
  - name: sine
    duration: 0.5 s
    setpoint: {{kind: sine, amplitude: 10 mm, frequency: 2 Hz, offset: 150 mm}}
    criteria: {{tracking_rmse: 8 mm}}
"""


def _load(tmp_path: Path, campaign: str) -> object:
    tmp_path.mkdir(parents=True, exist_ok=True)
    spec = tmp_path / "test.yaml"
    spec.write_text(HEAD + campaign)
    return load_test_file(spec, tmp_path / "cases")


def test_a_grid_expands_the_chosen_case_in_si_with_readable_names(tmp_path: Path) -> None:
    test = _load(tmp_path, """campaign:
  cases: [step]
  grid: {supply.pressure: [60 bar, 120], fluid.bulk_modulus: [1.4 GPa],
         valve.nominal_flow: [40 l/min, 2 l/s]}
""")
    names = [c.name for c in test.cases]
    assert names == ["step-001-60bar-14000bar-40l_per_min",
                     "step-002-60bar-14000bar-120l_per_min",
                     "step-003-120bar-14000bar-40l_per_min",
                     "step-004-120bar-14000bar-120l_per_min", "sine"]
    # hand conversions: 1 bar = 1e5 Pa, 1 GPa = 1e9 Pa, 40 l/min = 40e-3 m^3 / 60 s; a bare
    # number is in the key's datasheet unit (bar)
    first, last = test.cases[0].parameters, test.cases[3].parameters
    assert first["supply.pressure"] == pytest.approx(60e5)
    assert last["supply.pressure"] == pytest.approx(120e5)
    assert first["fluid.bulk_modulus"] == pytest.approx(1.4e9)
    assert first["valve.nominal_flow"] == pytest.approx(40e-3 / 60)
    assert last["valve.nominal_flow"] == pytest.approx(2e-3)
    assert test.cases[4].parameters == {} and test.cases[4].base == "sine"
    assert {c.base for c in test.cases[:4]} == {"step"}
    # the case's scenario holds the variation: its bench is the varied one
    bench = load_scenario(test.cases[3].scenario_file).bench
    assert bench["supply"]["pressure"] == pytest.approx(120e5)
    assert bench["fluid"]["bulk_modulus"] == pytest.approx(1.4e9)
    assert bench["valve"]["nominal_flow"] == pytest.approx(2e-3)
    assert test.campaign.plot == ["supply.pressure", "fluid.bulk_modulus"]


MONTE_CARLO = """campaign:
  cases: [step]
  monte_carlo: {samples: 50, seed: SEED, vary: {supply.pressure: [80 bar, 12 MPa],
                                                 mass: [20, 100 kg]}}
"""


def test_monte_carlo_is_seeded_reproducible_and_within_its_bounds(tmp_path: Path) -> None:
    draws = [[c.parameters for c in _load(tmp_path / str(i), MONTE_CARLO.replace(
        "SEED", str(seed))).cases if c.parameters] for i, seed in enumerate((1, 1, 2))]
    assert len(draws[0]) == 50 and draws[0] == draws[1] and draws[0] != draws[2]
    pressure = [d["supply.pressure"] for d in draws[0]]
    mass = [d["cylinder.mass"] for d in draws[0]]  # 'mass' is the unique tail of the key
    assert 80e5 <= min(pressure) and max(pressure) <= 120e5
    assert 20.0 <= min(mass) and max(mass) <= 100.0
    # 50 uniform draws cover their range: each end within 10 % of it (p > 0.99 for a seed)
    assert min(pressure) < 84e5 and max(pressure) > 116e5
    assert min(mass) < 28.0 and max(mass) > 92.0
    assert len(set(pressure)) == 50


@pytest.mark.parametrize(("campaign", "key", "words"), [
    ("campaign: {grid: {supply.pressure: [80 bar]}, monte_carlo: {samples: 3}}",
     "campaign", "one of grid or monte_carlo"),
    ("campaign: {grid: {supply.pressur: [80 bar]}}", "campaign.grid.supply.pressur",
     "unknown bench parameter"),
    ("campaign: {grid: {supply.pressure: [80 kg]}}", "campaign.grid.supply.pressure[0]",
     "kg"),
    ("campaign: {grid: {cylinder.mass: [-5 kg]}}", "campaign.grid.cylinder.mass[0]", "-5"),
    ("campaign: {grid: {cylinder.mass: 5 kg}}", "campaign.grid.cylinder.mass",
     "non-empty list"),
    ("campaign: {monte_carlo: {samples: 4, vary: {cylinder.mass: [50 kg, 20 kg]}}}",
     "campaign.monte_carlo.vary.cylinder.mass", "must be below"),
    ("campaign: {monte_carlo: {samples: 0, vary: {cylinder.mass: [5 kg, 20 kg]}}}",
     "campaign.monte_carlo.samples", "whole number"),
    ("campaign: {cases: [stepp], grid: {cylinder.mass: [5 kg]}}", "campaign.cases",
     "no case named 'stepp'"),
    ("campaign: {grid: {cylinder.mass: [5 kg]}, plot: [supply.pressure]}", "campaign.plot",
     "not a varied key"),
    ("campaign: {grid: {cylinder.mass: [5 kg]}, sampels: 3}", "campaign.sampels",
     "unknown key"),
])
def test_a_bad_campaign_names_file_and_key(tmp_path: Path, campaign: str, key: str,
                                           words: str) -> None:
    with pytest.raises(ConfigError) as err:
        _load(tmp_path, campaign + "\n")
    first = str(err.value).splitlines()[0]
    assert first.startswith(f"{tmp_path / 'test.yaml'}: {key}: "), first
    assert words in first


def test_cases_on_one_machine_hold_different_domains() -> None:
    """Dask-run cases lock their DDS domain: a second holder gets the next free id, and a
    released one is free again."""
    from hydrobench.hil.runner import domain_lock

    candidates = [47, 48]
    with domain_lock(candidates) as first:
        with domain_lock(candidates) as second:
            assert {first, second} == {47, 48}
    with domain_lock(candidates) as again:
        assert again == first


def test_a_varied_case_named_as_another_case_is_an_error(tmp_path: Path) -> None:
    clash = HEAD.replace("name: sine", "name: step-001-5kg")
    (tmp_path / "test.yaml").write_text(clash + "campaign: {cases: [step], grid: {"
                                        "cylinder.mass: [5 kg]}}\n")
    with pytest.raises(ConfigError) as err:
        load_test_file(tmp_path / "test.yaml", tmp_path / "cases")
    assert str(err.value) == (f"{tmp_path / 'test.yaml'}: campaign: case name 'step-001-5kg' "
                              "twice: a varied case is named as another case; rename that one")


def test_dask_tasks_hold_every_case_once_in_order() -> None:
    """200 cases go as 25 tasks of 8, 5 cases as 5 of 1, 40 as 20 of 2 (a sixteenth, at
    most 8), every case once and in the file's order."""
    from hydrobench.hil.runner import dask_chunks

    for total, tasks, size in ((200, 25, 8), (5, 5, 1), (40, 20, 2), (1000, 125, 8)):
        chunks = dask_chunks(list(range(total)))
        assert len(chunks) == tasks and max(len(c) for c in chunks) == size
        assert [x for c in chunks for x in c] == list(range(total))


def test_the_cli_reports_a_bad_campaign_in_one_line(tmp_path: Path) -> None:
    spec = tmp_path / "test.yaml"
    spec.write_text(HEAD + "campaign: {grid: {supply.pressure: [80 kg]}}\n")
    done = subprocess.run([sys.executable, "-m", "hydrobench.cli.main", "hil", str(spec),
                           "-o", str(tmp_path / "r")], capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert done.returncode != 0 and "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "campaign.grid.supply.pressure[0]" in lines[0], done.stderr


GRAPH_CAMPAIGN = """campaign:
  cases: [step]
  grid: {supply.pressure: [60 bar, 120 bar], cylinder.mass: [20 kg, 200 kg]}
  case_plots: failed
"""


def _verdicts(outcomes: list) -> list:
    return [(o.name, [(r.name, r.value, r.passed) for r in o.results]) for o in outcomes]


def test_serial_jobs_and_a_local_cluster_give_the_same_verdicts_and_the_summary(
        ros_env: dict, spare_domain: int, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A 2 x 2 grid of supply pressure and mass over a 30 mm step: the settling time
    criterion (0.26 s) fails at 60 bar and passes at 120 bar (the valve's flow, and so the
    loop gain, grows with the root of its pressure drop); serial, --jobs 2 and 2 Dask worker
    processes judge every case alike, to the measured values."""
    from distributed import LocalCluster

    from hydrobench.hil.runner import run_test_file

    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get(
        "PYTHONPATH", "")]))
    spec = tmp_path / "test.yaml"
    spec.write_text(HEAD + GRAPH_CAMPAIGN)
    domain = int(ros_env["ROS_DOMAIN_ID"])
    domains = [domain, spare_domain]
    runs = {}
    for how in ("serial", "jobs2", "dask"):
        out = tmp_path / how
        test = load_test_file(spec, out / "cases")
        if how == "dask":
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                outcomes = run_test_file(test, out, None, progress=False, domains=domains,
                                         dask=cluster.scheduler_address)
        else:
            outcomes = run_test_file(test, out, None, progress=False,
                                     jobs=1 if how == "serial" else 2, domains=domains)
        runs[how] = _verdicts(outcomes)
    assert runs["serial"] == runs["jobs2"] == runs["dask"]
    passed = {name: all(p for _, _, p in results) for name, results in runs["serial"]}
    assert passed == {"step-001-60bar-20kg": False, "step-002-60bar-200kg": False,
                      "step-003-120bar-20kg": True, "step-004-120bar-200kg": True,
                      "sine": True}
    out = tmp_path / "dask"
    with (out / "campaign.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["case"], r["supply.pressure (bar)"], r["cylinder.mass (kg)"], r["verdict"])
            for r in rows] == [("step-001-60bar-20kg", "60", "20", "FAIL"),
                               ("step-002-60bar-200kg", "60", "200", "FAIL"),
                               ("step-003-120bar-20kg", "120", "20", "PASS"),
                               ("step-004-120bar-200kg", "120", "200", "PASS")]
    assert "settling_time" in rows[0]["failed"] and rows[2]["failed"] == ""
    report = (out / "report.md").read_text()
    assert "## Campaign" in report and "**2 of 4 passed**" in report
    assert "| step-001-60bar-20kg | 60 | 20 | FAIL | settling_time |" in report
    assert (out / "campaign.png").stat().st_size > 10_000
    # case_plots: failed: a PNG of each failed varied case and of the plain case only
    assert sorted(p.name for p in out.glob("*.png")) == [
        "campaign.png", "sine.png", "step-001-60bar-20kg.png", "step-002-60bar-200kg.png"]
