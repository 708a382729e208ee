"""The HIL harness end to end: our PID passes, a detuned one fails, broken controllers
fail with their reason within the time budget, and the JUnit XML is well formed."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

TEST_FILE = f"""
scenario: {REPO / 'config/scenarios/position_servo.yaml'}
mode: lockstep
controller: {{ready_timeout: 8 s}}
cases:
  - name: step
    duration: 1.2 s
    budget: 60 s
    setpoint: {{kind: steps, initial: 150 mm, steps: [[0.2 s, 200 mm]]}}
    bench: {{cylinder: {{mass: 100 kg}}}}
    criteria: {{overshoot: 10 %, settling_time: 0.6 s, steady_state_error: 1 mm,
               max_chamber_pressure: 110 bar, no_end_stop_hit: true, no_command_timeout: true}}
"""


def _hil(tmp_path: Path, controller: str | None,
         text: str = TEST_FILE) -> tuple[int, dict, float]:
    spec = tmp_path / "test.yaml"
    spec.write_text(text)
    cmd = [sys.executable, "-m", "hydrobench.cli.main", "hil", str(spec), "-o",
           str(tmp_path / "report"), "--json", "--quiet"]
    if controller:
        cmd += ["--controller-cmd", controller]
    start = time.monotonic()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=REPO)
    assert "Traceback" not in done.stderr, done.stderr
    return done.returncode, json.loads(done.stdout), time.monotonic() - start


def test_our_pid_passes_and_the_reports_are_written(ros_env: dict, tmp_path: Path) -> None:
    code, verdict, _ = _hil(tmp_path, None)
    assert code == 0, verdict
    assert verdict["passed"] and verdict["cases"][0]["passed"]
    report = (tmp_path / "report" / "report.md").read_text()
    assert "1 of 1 cases passed" in report and "step.png" in report
    assert (tmp_path / "report" / "step.png").stat().st_size > 10_000
    suite = ET.parse(tmp_path / "report" / "junit.xml").getroot().find("testsuite")
    assert suite is not None and suite.get("failures") == "0"
    assert (tmp_path / "report" / "step" / "bag" / "metadata.yaml").exists()


def test_detuned_pid_fails_for_the_reason_stated(ros_env: dict, tmp_path: Path) -> None:
    detuned = f"{REPO / 'config/hil/detuned_controller.sh'} {{python}} {{scenario}} {{mode}}"
    code, verdict, _ = _hil(tmp_path, detuned)
    assert code == 1
    reasons = " ".join(verdict["cases"][0]["reasons"])
    assert "settling_time" in reasons and ">" in reasons
    failure = ET.parse(tmp_path / "report" / "junit.xml").getroot().find(
        "testsuite/testcase/failure")
    assert failure is not None and "settling_time" in failure.get("message")


def test_crashing_controller_fails_with_its_reason(ros_env: dict, tmp_path: Path) -> None:
    code, verdict, elapsed = _hil(tmp_path, "sleep 1; exit 3")
    assert code == 1
    reasons = " ".join(verdict["cases"][0]["reasons"])
    assert "exited with code 3" in reasons
    assert elapsed < 120


def test_silent_controller_fails_within_the_budget(ros_env: dict, tmp_path: Path) -> None:
    code, verdict, elapsed = _hil(tmp_path, "sleep 600")
    assert code == 1
    reasons = " ".join(verdict["cases"][0]["reasons"])
    assert "never published" in reasons
    assert elapsed < 120, "the harness must not hang on a silent controller"


PORT_FILE = TEST_FILE[:TEST_FILE.index("cases:")] + """cases:
  - name: ports
    duration: 0.8 s
    setpoint: {kind: steps, initial: 150 mm, steps: [[0.1 s, 200 mm]]}
    criteria: {max_p_port_a: 150 bar, max_p_port_b: 30 bar, min_p_b: 2 bar}
"""


def test_port_pressure_criteria_judge_the_recorded_port_signals(ros_env: dict,
                                                               tmp_path: Path) -> None:
    """A 50 mm step of our PID: port A stays far below 150 bar (passes), port B rises above
    30 bar (fails, its reason naming the signal); the reported value is the bag's own
    largest port B pressure, gauge in bar."""
    from hydrobench.io import read_series

    code, verdict, _ = _hil(tmp_path, None, PORT_FILE)
    assert code == 1
    reasons = verdict["cases"][0]["reasons"]
    assert len(reasons) == 1 and reasons[0].startswith("max_p_port_b "), reasons
    _, p_b = read_series(tmp_path / "report" / "ports" / "bag", "/bench/pressure/port_b")
    assert reasons[0] == f"max_p_port_b {(p_b.max() - 101325.0) / 1e5:.4g} bar > 30 bar"
    report = (tmp_path / "report" / "report.md").read_text()
    assert "| max_p_port_a | pass | max_p_port_a " in report and "bar <= 150 bar" in report
    assert "| min_p_b | pass |" in report


@pytest.mark.parametrize("bias", [0.005])
def test_run_with_a_fault_file_shifts_the_measurement(ros_env: dict, tmp_path: Path,
                                                      bias: float) -> None:
    """`hydrobench run --faults`: a position sensor bias shows on the recorded position."""
    from hydrobench.io import read_series_many

    faults = tmp_path / "faults.yaml"
    faults.write_text(f"faults: [{{kind: sensor_bias, signal: position, bias: {bias} m, "
                      "start: 0.5 s}]\n")
    (tmp_path / "s.yaml").write_text(
        f"bench: {REPO / 'config/bench.yaml'}\ncircuit: open_loop\nduration: 1 s\n"
        "stimulus: {kind: steps, initial: 0 V}\n")
    for name, extra in (("plain", []), ("biased", ["--faults", str(faults)])):
        done = subprocess.run([sys.executable, "-m", "hydrobench.cli.main", "run",
                               str(tmp_path / "s.yaml"), "-o", str(tmp_path / name), *extra],
                              capture_output=True, text=True, timeout=120, cwd=REPO)
        assert done.returncode == 0, done.stderr
    key = ("/bench/cylinder/joint_state", "position")
    t, plain = read_series_many(tmp_path / "plain", [key])[key]
    _, biased = read_series_many(tmp_path / "biased", [key])[key]
    late = t >= 0.5
    assert abs(float((biased - plain)[late].mean()) - bias) < 1e-9
    assert float(abs(biased - plain)[~late].max()) == 0.0


PARALLEL_FILE = f"""
scenario: {REPO / 'config/scenarios/position_servo.yaml'}
mode: lockstep
controller: {{ready_timeout: 30 s}}
cases:
  - name: step
    duration: 0.8 s
    setpoint: {{kind: steps, initial: 150 mm, steps: [[0.1 s, 180 mm]]}}
    criteria: {{overshoot: 5 %, settling_time: 0.5 s, steady_state_error: 1 mm}}
  - name: heavy_noisy
    duration: 0.8 s
    setpoint: {{kind: steps, initial: 150 mm, steps: [[0.1 s, 130 mm]]}}
    bench: {{cylinder: {{mass: 100 kg}}}}
    faults: [{{kind: sensor_noise, signal: position, std: 0.05 mm}}]
    criteria: {{overshoot: 1 %, settling_time: 0.3 s, steady_state_error: 1 mm}}
  - name: sine
    duration: 0.8 s
    setpoint: {{kind: sine, amplitude: 10 mm, frequency: 2 Hz, offset: 150 mm}}
    criteria: {{tracking_rmse: 8 mm, max_valve_command: 10 V}}
"""


def test_parallel_cases_give_the_serial_verdicts(ros_env: dict, spare_domain: int,
                                                 tmp_path: Path) -> None:
    """`--jobs 2`: the cases run two at a time on two DDS domains, with the serial run's
    measured values and verdicts (lockstep is deterministic, the noise seeded)."""
    from hydrobench.hil.runner import run_test_file
    from hydrobench.hil.spec import load_test_file

    spec = tmp_path / "test.yaml"
    spec.write_text(PARALLEL_FILE)
    domain = int(ros_env["ROS_DOMAIN_ID"])
    verdicts = []
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        test = load_test_file(spec, out / "cases")
        outcomes = run_test_file(test, out, None, progress=False, jobs=jobs,
                                 domains=[domain, spare_domain])
        verdicts.append([(o.name, [(r.name, r.value, r.passed) for r in o.results])
                         for o in outcomes])
        assert (out / "junit.xml").exists()
    assert [name for name, _ in verdicts[0]] == ["step", "heavy_noisy", "sine"]
    assert verdicts[0] == verdicts[1]
    # both outcomes occur, so equal verdicts are not a matter of everything passing
    flags = {passed for _, results in verdicts[0] for _, _, passed in results}
    assert flags == {True, False}


def test_a_bag_without_commands_says_the_controller_never_published(tmp_path: Path) -> None:
    """A graph that connected to some command publisher which never sent a command leaves
    a bag without the command topic: the verdict says so, not just that it is unusable."""
    from hydrobench.hil.runner import _record
    from hydrobench.io import BagWriter
    from hydrobench.io import topics as T

    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        for k in range(5):
            t_ns = k * 1_000_000
            writer.write_joint_state("/bench/cylinder/joint_state", t_ns, ["cylinder"],
                                     [0.1], [0.0], [0.0])
            writer.write_float64(T.SETPOINT.name, t_ns, 0.15)
            for topic in (T.PRESSURE_A.name, T.PRESSURE_B.name):
                writer.write_fluid_pressure(topic, t_ns, 50e5)
    problems: list[str] = []
    record = _record(bag, "cylinder", "position", 0.5, problems)
    assert len(record.time) == 0
    assert len(problems) == 1 and problems[0].startswith(
        "the controller never published a valve command"), problems
