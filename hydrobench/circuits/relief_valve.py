"""Test system of the single-stage pressure relief valve (chapter Fig. 52, Eq. 2.61).

A flow source (Qp - Qe, the input) fills the volume V in front of the valve::

    p1' = Be / V (Qp - Qe - Q1)                    (2.61)

with the spool valve (Eq. 2.67, 2.73-2.74) or the conical-poppet valve
(Eq. 2.31, 2.55-2.60) of :mod:`hydrobench.model.components`. States: p1 (gauge Pa),
x (m). Boundaries (chapter, after Eq. 2.74): x >= 0 (and x <= x_max), p1 >= 0.

Scenarios: the response of p1 to a flow step (Fig. 55-56) and the static p1(Q1) of a
slow flow ramp (Fig. 57) for three settings (Fig. 58).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import relief_poppet, relief_spool, spool_valve
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.volume import pressure_rate_bounded

SPOOL = 0
POPPET = 1

BE = 0           # effective bulk modulus, Pa
VOLUME = 1       # m^3
VARIANT = 2      # SPOOL or POPPET
OFFSET = 3       # the valve's own parameter vector follows

STATES = ("p1", "x")
OUTPUTS = ("q1", "q_in", "force")

_CIRCUIT = {
    "bulk_modulus": S.BULK_MODULUS, "volume": S.VOLUME, "step_flow": S.FLOW,
    "step_time": S.INSTANT_MS, "step_duration": S.DURATION_MS, "ramp_start_flow": S.FLOW_OR_ZERO,
    "ramp_flow": S.FLOW, "ramp_time": S.DURATION,
    "settings": Param("list", "bar", columns=("pressure", "")),
}
SPECS = {
    SPOOL: {"valve": relief_spool.SPEC, "test_circuit": _CIRCUIT},
    POPPET: {"valve": relief_poppet.SPEC,
             "test_circuit": {**_CIRCUIT,
                              "flange_factors": Param("list", "", columns=("number", ""))}},
}
FILES = {SPOOL: "relief_valve_spool", POPPET: "relief_valve_poppet"}


def valve_vector(variant: int, valve: dict[str, Any]) -> np.ndarray:
    """The component's parameter vector from the SI ``valve`` section."""
    return spool_valve.vector(valve) if variant == SPOOL else relief_poppet.vector(valve)


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the test system (Eq. 2.61 with Eq. 2.67/2.73 or the poppet's)."""
    vp = p[OFFSET:]
    p1 = max(y[0], 0.0)
    if int(p[VARIANT]) == SPOOL:
        x = min(max(y[1], 0.0), vp[relief_spool.X_MAX])
        q1 = relief_spool.main_flow(x, p1, vp)
        v = relief_spool.velocity(x, p1, vp)
        force = relief_spool.net_force(x, p1, vp)
    else:
        x = min(max(y[1], 0.0), vp[relief_poppet.X_MAX])
        q1 = relief_poppet.main_flow(x, p1, vp)
        v = relief_poppet.velocity(x, p1, vp)
        force = relief_poppet.net_force(x, p1, vp)
    q_in = np.interp(t, tt, uu[0])
    dy[0] = pressure_rate_bounded(p[BE], p[VOLUME], q_in - q1, 0.0, y[0], 0.0)
    dy[1] = v
    out[0], out[1], out[2] = q1, q_in, force


@kernel
def project(y, p) -> None:
    """The boundaries p1 >= 0 and 0 <= x <= x_max after a step."""
    x_max = p[OFFSET + relief_spool.X_MAX] if int(p[VARIANT]) == SPOOL else \
        p[OFFSET + relief_poppet.X_MAX]
    y[0] = max(y[0], 0.0)
    y[1] = min(max(y[1], 0.0), x_max)


def build(variant: int, values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None, p1_0: float = 0.0) -> Circuit:
    """The test circuit from the SI ``values`` of its file (FILES[variant]); default
    inputs: the flow step of Fig. 55 (test_circuit values)."""
    valve, rig = values["valve"], values["test_circuit"]
    params = np.concatenate(([rig["bulk_modulus"], rig["volume"], float(variant)],
                             valve_vector(variant, valve)))
    if inputs is None:
        inputs = input_table([(0.0, [0.0]), (rig["step_time"], [0.0]),
                              (rig["step_time"], [rig["step_flow"]]),
                              (rig["step_duration"], [rig["step_flow"]])])
    return Circuit(f"relief_valve_{'spool' if variant == SPOOL else 'poppet'}", rhs, project,
                   params, inputs[0], inputs[1], np.array([p1_0, 0.0]), np.array([1e5, 1e-5]),
                   STATES, OUTPUTS, {"p1": (0.0, np.inf), "x": (0.0, valve["max_opening"])})


def step_response(variant: int, values: dict[str, dict[str, Any]],
                  realtime: bool = False) -> Result:
    """p1 and x after the flow step of Fig. 55 (Fig. 56)."""
    circuit = build(variant, values)
    duration = values["test_circuit"]["step_duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 1601)


def ramp_inputs(rig: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The slow flow ramp of Fig. 57: ramp_start_flow -> ramp_flow over ramp_time."""
    return input_table([(0.0, [rig["ramp_start_flow"]]), (rig["ramp_time"], [rig["ramp_flow"]])])


def static_curves(variant: int, values: dict[str, dict[str, Any]], key: str = "setting",
                  levels: list[float] | None = None) -> list[tuple[float, Result]]:
    """(level, result) of the slow ramp (Fig. 57) for each setting (Fig. 58).

    Each run starts from the valve settled at the ramp's first flow (just cracked).
    ``key`` is the valve parameter varied (``setting`` by default, ``flange_factor`` for
    the impulse-flange comparison); ``levels`` default to the file's list.
    """
    rig = values["test_circuit"]
    if levels is None:
        levels = rig["settings"] if key == "setting" else rig["flange_factors"]
    runs = []
    for level in levels:
        changed = {"valve": {**values["valve"], key: level}, "test_circuit": rig}
        circuit = build(variant, changed, ramp_inputs(rig)).settled(1.0)
        runs.append((level, circuit.offline(rig["ramp_time"], 801, max_step=0.01)))
    return runs
