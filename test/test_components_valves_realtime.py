"""Every test circuit at the real-time step (0.2 ms, ROS2): finite, bounded, no chattering.

Each run covers its scenario's whole duration (including every input step) and is
compared with the accurate offline solution (solve_ivp BDF): the final states agree,
the spool (or other bounded state) reverses and reaches its stops no more often than in
the accurate solution (plus a few samples' worth), and never leaves its bounds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from hydrobench.circuits import (
    accumulator,
    counterbalance,
    directional_valve,
    flow_control_2way,
    flow_control_3way,
    pressure_reducing,
    relief_valve,
    restriction,
    semi_empirical_relief,
)
from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.config.components import shipped

LPM = 1e-3 / 60.0


def _relief_ramp() -> Circuit:
    rig = shipped(relief_valve.FILES[relief_valve.SPOOL])["test_circuit"]
    return relief_valve.build(relief_valve.SPOOL, shipped("relief_valve_spool"),
                              relief_valve.ramp_inputs(rig)).settled(1.0)


def _relief_on_off() -> Circuit:
    """Flow on, off (the spool lands on its seat, p1 decays) and on again."""
    q = 30 * LPM
    steps = input_table([(0.0, [q]), (0.04, [q]), (0.04, [0.0]), (0.08, [0.0]), (0.08, [q]),
                         (0.12, [q])])
    return relief_valve.build(relief_valve.SPOOL, shipped("relief_valve_spool"), steps)


def _two_way_sweep() -> Circuit:
    values = shipped("flow_control_valve_2way")
    return flow_control_2way.build(values, flow_control_2way.sweep_inputs(values, 8e-6),
                                   throttle=8e-6).settled(0.2)


def _with(build: Callable[..., Circuit], file: str, *variant: int) -> Callable[[], Circuit]:
    """A builder of the circuit ``build`` with the shipped values of ``file``."""
    return lambda: build(*variant, shipped(file))


def _settled(build: Callable[..., Circuit], file: str) -> Callable[[], Circuit]:
    return lambda: build(shipped(file)).settled(0.2)


_DIR = directional_valve
CASES: dict[str, tuple[Callable[[], Circuit], float, str]] = {
    "relief_spool_step": (_with(relief_valve.build, "relief_valve_spool", relief_valve.SPOOL),
                          0.08, "x"),
    "relief_poppet_step": (_with(relief_valve.build, "relief_valve_poppet",
                                 relief_valve.POPPET), 0.15, "x"),
    "relief_spool_ramp": (_relief_ramp, 4.0, "x"),
    "relief_spool_on_off": (_relief_on_off, 0.12, "x"),
    "pressure_reducing": (_settled(pressure_reducing.build, "pressure_reducing_valve"), 0.4,
                          "x"),
    "flow_control_2way_step": (_settled(flow_control_2way.build, "flow_control_valve_2way"),
                               0.12, "x"),
    "flow_control_2way_sweep": (_two_way_sweep, 4.0, "x"),
    "flow_control_3way_sweep": (_settled(flow_control_3way.build, "flow_control_valve_3way"),
                                4.0, "x"),
    "counterbalance_held": (_with(counterbalance.build, "counterbalance_valve",
                                  counterbalance.HELD), 2.0, "x"),
    "counterbalance_cylinder": (_with(counterbalance.build, "counterbalance_valve",
                                      counterbalance.CYLINDER), 4.0, "x"),
    "accumulator": (_with(accumulator.build, "accumulator"), 10.0, "v_oil"),
    "solenoid_valve": (_with(_DIR.build, _DIR.FILES[_DIR.SOLENOID], _DIR.SOLENOID), 0.16, "x"),
    "first_order_valve": (_with(_DIR.build, _DIR.FILES[_DIR.FIRST_ORDER], _DIR.FIRST_ORDER),
                          0.16, "x"),
    "cv_valve": (_with(_DIR.build, _DIR.FILES[_DIR.CV], _DIR.CV), 0.16, "u"),
    "semi_empirical_relief": (lambda: semi_empirical_relief.build(
        semi_empirical_relief.with_static(shipped("semi_empirical_relief"))), 0.1, "k"),
    "restriction_table": (_with(restriction.build, "restriction_table", restriction.TABLE),
                          2.0, "p"),
    "restriction_kv": (_with(restriction.build, "restriction_table", restriction.KV), 2.0, "p"),
}


def _reversals(values: np.ndarray) -> int:
    """Sign changes of the increments that are above 0.1 % of the largest increment."""
    steps = np.diff(values)
    largest = np.abs(steps).max()
    if largest == 0.0:
        return 0
    signs = np.sign(steps[np.abs(steps) > 1e-3 * largest])
    return int(np.sum(signs[1:] != signs[:-1]))


def _stop_arrivals(values: np.ndarray, low: float, high: float) -> int:
    """How often the state arrives at one of its bounds (within 1e-6 of its range)."""
    span = high - low if np.isfinite(high - low) else max(np.ptp(values), 1.0)
    at = (values <= low + 1e-6 * span) | (values >= high - 1e-6 * span)
    return int(np.sum(at[1:] & ~at[:-1]))


@pytest.mark.parametrize("name", list(CASES))
def test_realtime_step_is_stable_bounded_and_does_not_chatter(name: str) -> None:
    build, duration, tracked = CASES[name]
    circuit = build()
    fast: Result = circuit.realtime(duration)
    accurate: Result = circuit.offline(duration, 4001)
    assert np.all(np.isfinite(fast.y))
    for state, (low, high) in circuit.bounds.items():
        assert np.all(fast[state] >= low), state
        assert np.all(fast[state] <= high), state
    low, high = circuit.bounds.get(tracked, (-np.inf, np.inf))
    assert _reversals(fast[tracked]) <= _reversals(accurate[tracked]) + 4
    assert _reversals(fast[tracked]) <= 12
    assert _stop_arrivals(fast[tracked], low, high) <= _stop_arrivals(accurate[tracked], low,
                                                                      high) + 1
    scale = np.maximum(np.abs(accurate.y[-1]), circuit.scales)
    assert np.all(np.abs(fast.y[-1] - accurate.y[-1]) <= 0.01 * scale)
