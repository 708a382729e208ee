"""Test system of the three-way flow control valve (chapter Fig. 69, Eq. 2.75, 2.101-2.104).

Ideal pump flow Qp into the pump line p1, the main throttle At to the outlet volume p2
with a load orifice k1, the compensator bypassing the surplus to tank::

    p1' = Be / V1 (Qp - Q1 - Qe - Qt)                  (2.104)
    p2' = Be / V2 (Q1 - Qe1),   Qe1 = k1 sqrt(p2)      (2.75)

with Q1, Qt and x' of Eq. 2.101-2.103. States: p1, p2 (gauge Pa), x (m). Inputs: k1
(m^3/(s Pa^0.5)) and Qe (m^3/s, another consumer on the pump line, zero in the chapter's
test). Boundaries (chapter): x >= 0 (and x <= x_max), p1 >= 0, p2 >= 0. Fig. 70: k1 swept
slowly gives the nominal charts Q1 and p1 - p2 against the load pressure p2.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import flow_control_3way as fcv
from hydrobench.model.components import spool_valve
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import turbulent_flow
from hydrobench.model.volume import pressure_rate_bounded

BE = 0
V1 = 1
V2 = 2
QP = 3
THROTTLE = 4
OFFSET = 5

STATES = ("p1", "p2", "x")
OUTPUTS = ("q1", "qt", "qe1")

SPEC = {
    "valve": fcv.SPEC,
    "test_circuit": {
        "bulk_modulus": Param("pressure", "GPa", positive=True),
        "pump_volume": Param("volume", "l", positive=True),
        "load_volume": Param("volume", "l", positive=True),
        "pump_flow": Param("flow", "l/min", min=0.0),
        "throttle_areas": Param("list", "mm^2", columns=("area", "")),
        "sweep_p2_low": Param("pressure", "bar", positive=True),
        "sweep_p2_high": Param("pressure", "bar", positive=True),
        "ramp_time": Param("time", "s", positive=True),
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the test system (Eq. 2.75, 2.101-2.104)."""
    vp = p[OFFSET:]
    p1 = max(y[0], 0.0)
    p2 = max(y[1], 0.0)
    x = min(max(y[2], 0.0), vp[fcv.X_MAX])
    k1 = np.interp(t, tt, uu[0])
    qe = np.interp(t, tt, uu[1])
    q1 = fcv.throttle_flow(p[THROTTLE], p1, p2, vp)
    qt = fcv.bypass_flow(x, p1, vp)
    qe1 = turbulent_flow(k1, p2, vp[fcv.DP0])
    dy[0] = pressure_rate_bounded(p[BE], p[V1], p[QP] - q1 - qe - qt, 0.0, y[0], 0.0)
    dy[1] = pressure_rate_bounded(p[BE], p[V2], q1 - qe1, 0.0, y[1], 0.0)
    dy[2] = fcv.velocity(x, p1, p2, vp)
    out[0] = q1
    out[1] = qt
    out[2] = qe1


@kernel
def project(y, p) -> None:
    """The boundaries p1, p2 >= 0 and 0 <= x <= x_max after a step."""
    y[0] = max(y[0], 0.0)
    y[1] = max(y[1], 0.0)
    y[2] = min(max(y[2], 0.0), p[OFFSET + fcv.X_MAX])


def nominal_flow(valve: dict[str, Any], throttle: float) -> float:
    """Qn = Cd At sqrt(2 dp_set / rho) in m^3/s, the flow the compensator aims at."""
    return (valve["discharge_coefficient"] * throttle
            * math.sqrt(2.0 * valve["setting"] / valve["density"]))


def sweep_inputs(values: dict[str, dict[str, Any]], throttle: float,
                 points: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """k1 = Qn / sqrt(p2_target), p2_target linear from sweep_p2_low to sweep_p2_high.

    The second input (k2 or Qe) stays zero.
    """
    rig = values["test_circuit"]
    qn = nominal_flow(values["valve"], throttle)
    start, end, duration = rig["sweep_p2_low"], rig["sweep_p2_high"], rig["ramp_time"]
    rows = []
    for t in np.linspace(0.0, duration, points):
        rows.append((t, [qn / math.sqrt(start + (end - start) * t / duration), 0.0]))
    return input_table(rows)


def build(values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None,
          throttle: float | None = None) -> Circuit:
    """The test circuit; default inputs: the k1 sweep of Fig. 70, starting empty."""
    valve, rig = values["valve"], values["test_circuit"]
    at = valve["throttle_area"] if throttle is None else throttle
    params = np.concatenate(([rig["bulk_modulus"], rig["pump_volume"], rig["load_volume"],
                              rig["pump_flow"], at], spool_valve.vector(valve)))
    tt, uu = sweep_inputs(values, at) if inputs is None else inputs
    return Circuit("flow_control_valve_3way", rhs, project, params, tt, uu,
                   np.zeros(3), np.array([1e5, 1e5, 1e-5]), STATES, OUTPUTS,
                   {"p1": (0.0, np.inf), "p2": (0.0, np.inf),
                    "x": (0.0, valve["max_opening"])})


def chart(values: dict[str, dict[str, Any]],
          areas: list[float] | None = None) -> list[tuple[float, Result]]:
    """(At, result) of the slow k1 sweep for each throttle area (Fig. 70)."""
    rig = values["test_circuit"]
    runs = []
    for at in rig["throttle_areas"] if areas is None else areas:
        circuit = build(values, sweep_inputs(values, at), throttle=at).settled(0.2)
        runs.append((at, circuit.offline(rig["ramp_time"], 801, max_step=0.01)))
    return runs
