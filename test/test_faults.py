"""Each injectable fault changes what the plant does or reports as it should."""

from __future__ import annotations

import numpy as np
import pytest

from hydrobench.model import layout as L
from hydrobench.simulation.faults import Fault, FaultError, FaultInjector
from hydrobench.simulation.plant import Plant

TICK = 1e-3


def _run(bench: dict, faults: list[Fault], command, duration: float = 0.6,  # noqa: ANN001
         seed: int = 7) -> dict[str, np.ndarray]:
    """Tick a plant with the injector in the loop; columns of the published samples."""
    plant = Plant(bench)
    injector = FaultInjector(faults, seed=seed)
    rows: dict[str, list[float]] = {"time": [], "position": [], "true_position": [],
                                    "p_supply": [], "spool": [], "published": []}
    for k in range(int(round(duration / TICK))):
        t = k * TICK
        injector.act_on_plant(t, plant)
        truth = plant.sample()
        shown = injector.sample(t, truth)
        rows["time"].append(t)
        rows["true_position"].append(truth.position)
        rows["position"].append(np.nan if shown is None else shown.position)
        rows["p_supply"].append(truth.p_supply)
        rows["spool"].append(truth.spool)
        rows["published"].append(shown is not None)
        plant.advance(t + TICK, injector.command(t, command(t)))
    return {name: np.array(values) for name, values in rows.items()}


def step(t: float) -> float:
    return 2.0 if t >= 0.1 else 0.0


def test_noise_has_the_given_spread(bench: dict) -> None:
    run = _run(bench, [Fault("sensor_noise", std=1e-4)], step)
    residual = run["position"] - run["true_position"]
    assert np.std(residual) == pytest.approx(1e-4, rel=0.1)
    assert abs(np.mean(residual)) < 2e-5


def test_bias_is_added_exactly(bench: dict) -> None:
    run = _run(bench, [Fault("sensor_bias", bias=0.002, start=0.2)], step)
    late = run["time"] >= 0.2
    assert np.allclose(run["position"][late] - run["true_position"][late], 0.002, atol=1e-15)
    assert np.array_equal(run["position"][~late], run["true_position"][~late])


def test_quantization_rounds_to_the_adc_step(bench: dict) -> None:
    run = _run(bench, [Fault("quantization", bits=8, low=0.0, high=0.3)], step)
    lsb = 0.3 / 255
    codes = run["position"] / lsb
    assert np.allclose(codes, np.round(codes), atol=1e-9)
    assert np.max(np.abs(run["position"] - run["true_position"])) <= lsb / 2 + 1e-15


def test_sensor_delay_shifts_by_the_delay(bench: dict) -> None:
    run = _run(bench, [Fault("sensor_delay", delay=0.005)], step)
    assert np.array_equal(run["position"][5:], run["true_position"][:-5])


def test_dropout_drops_about_the_given_share(bench: dict) -> None:
    run = _run(bench, [Fault("dropout", probability=0.2)], step)
    assert np.mean(~run["published"]) == pytest.approx(0.2, abs=0.05)


def test_frozen_sensor_holds_its_last_value(bench: dict) -> None:
    run = _run(bench, [Fault("frozen", start=0.2, stop=0.4)], step)
    window = (run["time"] >= 0.2) & (run["time"] < 0.4)
    assert np.all(run["position"][window] == run["true_position"][run["time"] == 0.2][0])
    assert np.ptp(run["true_position"][window]) > 1e-3, "the real piston kept moving"


def test_command_delay_delays_the_motion(bench: dict) -> None:
    plain = _run(bench, [], step)
    delayed = _run(bench, [Fault("command_delay", delay=0.02)], step)
    speed_plain = np.diff(plain["true_position"]) / TICK
    speed_delayed = np.diff(delayed["true_position"]) / TICK
    assert np.allclose(speed_delayed[20:], speed_plain[:-20], atol=1e-4)
    assert np.max(np.abs(speed_delayed[100:120])) < 0.01, "nothing moves before the delay"


def test_stuck_spool_freezes_the_spool(bench: dict) -> None:
    run = _run(bench, [Fault("stuck_spool", start=0.105)], step)
    late = run["time"] >= 0.106
    assert np.all(run["spool"][late] == run["spool"][late][0])
    assert 0.0 < run["spool"][late][0] < 2.0, "stuck part-way open"


def test_supply_drop_lowers_the_supply_and_slows_the_piston(bench: dict) -> None:
    plain = _run(bench, [], step)
    dropped = _run(bench, [Fault("supply_drop", start=0.3, pressure=101325.0 + 40e5)], step)
    late = dropped["time"] >= 0.3
    assert np.allclose(dropped["p_supply"][late], 101325.0 + 40e5)
    speed_plain = np.diff(plain["true_position"])[-50:].mean()
    speed_dropped = np.diff(dropped["true_position"])[-50:].mean()
    assert speed_dropped < 0.8 * speed_plain


def test_pump_failure_lets_the_supply_pressure_collapse(bench: dict) -> None:
    bench["supply"]["type"] = "pump"
    run = _run(bench, [Fault("pump_failure", start=0.3)], step, duration=0.8)
    before = run["p_supply"][run["time"] < 0.3][-1]
    assert before > 90e5
    assert run["p_supply"][-1] < 0.2 * before
    assert Plant(bench).params[L.PUMP_FLOW] > 0, "the fault acts on its own plant only"


def test_bad_fault_is_reported() -> None:
    with pytest.raises(FaultError, match="unknown fault kind"):
        Fault("melted_seal")
    with pytest.raises(FaultError, match="unknown signal"):
        Fault("sensor_noise", signal="colour")
