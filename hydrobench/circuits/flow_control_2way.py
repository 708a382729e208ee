"""Test system of the two-way flow control valve (chapter Fig. 63, Eq. 2.75, 2.96, 2.100).

Constant supply ps, the valve with the intermediate volume eliminated (Eq. 2.95-2.96,
2.100) and the outlet volume with a load orifice k1 and a consumer k2::

    p2' = Be / V (Q1 - Qe1 - Qe2),   Qe1 = k1 sqrt(p2),   Qe2 = k2 sqrt(p2)     (2.75)

States: p2 (gauge Pa), x (m). Inputs: k1, k2 (m^3/(s Pa^0.5)). Boundaries (chapter):
0 <= x <= x_max, p2 >= 0. Fig. 66: k1 swept slowly with k2 = 0 gives Q1 against
ps - p2 for several At; Fig. 67: k2 switched on stepwise gives the p2 response.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table, outlet_volume, sweep_chart
from hydrobench.model._jit import kernel
from hydrobench.model.components import flow_control_2way as fcv
from hydrobench.model.components import spec as S
from hydrobench.model.components import spool_valve
from hydrobench.model.components.spec import Param

BE = 0
VOLUME = 1
PS = 2
THROTTLE = 3
OFFSET = 4

STATES = ("p2", "x")
OUTPUTS = ("q1", "p1", "qe1", "qe2")

SPEC = {
    "valve": fcv.SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "volume": S.VOLUME, "supply_pressure": S.PRESSURE,
        "throttle_areas": Param("list", "mm^2", columns=("area", "")),
        "sweep_p2_high": S.PRESSURE, "sweep_p2_low": S.PRESSURE, "ramp_time": S.DURATION,
        "step_k1": S.ORIFICE, "step_k2": S.ORIFICE_OR_ZERO, "step_time": S.INSTANT_MS,
        "step_duration": S.DURATION_MS,
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the test system (Eq. 2.75 with Eq. 2.96, 2.100)."""
    vp = p[OFFSET:]
    p2 = max(y[0], 0.0)
    x = min(max(y[1], 0.0), vp[fcv.X_MAX])
    k1 = np.interp(t, tt, uu[0])
    k2 = np.interp(t, tt, uu[1])
    q1 = fcv.flow(x, p[THROTTLE], p[PS], p2, vp)
    dy[0], qe1, qe2 = outlet_volume(p[BE], p[VOLUME], q1, k1, k2, y[0], vp[fcv.DP0])
    dy[1] = fcv.velocity(x, p[THROTTLE], p[PS], p2, vp)
    p1 = fcv.intermediate_pressure(x, p[THROTTLE], p[PS], p2, vp)
    out[0], out[1], out[2], out[3] = q1, p1, qe1, qe2


@kernel
def project(y, p) -> None:
    """The boundaries p2 >= 0 and 0 <= x <= x_max after a step."""
    y[0] = max(y[0], 0.0)
    y[1] = min(max(y[1], 0.0), p[OFFSET + fcv.X_MAX])


def build(values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None,
          throttle: float | None = None) -> Circuit:
    """The test circuit; default inputs: the k2 step of Fig. 67 (settled before it)."""
    valve, rig = values["valve"], values["test_circuit"]
    at = valve["throttle_area"] if throttle is None else throttle
    params = np.concatenate(([rig["bulk_modulus"], rig["volume"], rig["supply_pressure"], at],
                             spool_valve.vector(valve)))
    if inputs is None:
        k1, k2, ts = rig["step_k1"], rig["step_k2"], rig["step_time"]
        inputs = input_table([(0.0, [k1, 0.0]), (ts, [k1, 0.0]), (ts, [k1, k2]),
                              (rig["step_duration"], [k1, k2])])
    return Circuit("flow_control_valve_2way", rhs, project, params, inputs[0], inputs[1],
                   np.array([0.0, valve["max_opening"]]), np.array([1e5, 1e-5]), STATES,
                   OUTPUTS, {"p2": (0.0, np.inf), "x": (0.0, valve["max_opening"])})


def step_response(values: dict[str, dict[str, Any]], realtime: bool = False) -> Result:
    """p2, x and Q1 after the consumer k2 is switched on (Fig. 67), from rest."""
    circuit = build(values).settled(0.2)
    duration = values["test_circuit"]["step_duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 1201)


def sweep_inputs(values: dict[str, dict[str, Any]], throttle: float,
                 points: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """The static sweep of Fig. 66; the second input (k2) stays zero.

    k1 opens linearly from 0 (outlet blocked, p2 = ps) over the first fifth of ramp_time,
    then follows k1 = Qn / sqrt(p2_target) with p2_target linear from sweep_p2_high to
    sweep_p2_low, so that ps - p2 covers both the open compensator and its control range.
    """
    rig = values["test_circuit"]
    qn = spool_valve.compensated_flow(values["valve"], throttle)
    start, end, duration = rig["sweep_p2_high"], rig["sweep_p2_low"], rig["ramp_time"]
    rows = [(0.0, [0.0, 0.0])]
    t_open = 0.2 * duration
    for t in np.linspace(t_open, duration, points):
        target = start + (end - start) * (t - t_open) / (duration - t_open)
        rows.append((t, [qn / math.sqrt(target), 0.0]))
    return input_table(rows)


def chart(values: dict[str, dict[str, Any]],
          areas: list[float] | None = None) -> list[tuple[float, Result]]:
    """(At, result) of the slow k1 sweep for each throttle area (Fig. 66)."""
    return sweep_chart(build, sweep_inputs, values, areas)
