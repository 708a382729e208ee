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

from hydrobench.circuits.base import Circuit, Result, input_table, sweep_chart
from hydrobench.model._jit import kernel
from hydrobench.model.components import flow_control_3way as fcv
from hydrobench.model.components import spec as S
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
        "bulk_modulus": S.BULK_MODULUS, "pump_volume": S.VOLUME, "load_volume": S.VOLUME,
        "pump_flow": S.FLOW_OR_ZERO,
        "throttle_areas": Param("list", "mm^2", columns=("area", "")),
        "sweep_p2_low": S.PRESSURE, "sweep_p2_high": S.PRESSURE, "ramp_time": S.DURATION,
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
    out[0], out[1], out[2] = q1, qt, qe1


@kernel
def project(y, p) -> None:
    """The boundaries p1, p2 >= 0 and 0 <= x <= x_max after a step."""
    y[0] = max(y[0], 0.0)
    y[1] = max(y[1], 0.0)
    y[2] = min(max(y[2], 0.0), p[OFFSET + fcv.X_MAX])


def sweep_inputs(values: dict[str, dict[str, Any]], throttle: float,
                 points: int = 41) -> tuple[np.ndarray, np.ndarray]:
    """k1 = Qn / sqrt(p2_target), p2_target linear from sweep_p2_low to sweep_p2_high.

    The second input (k2 or Qe) stays zero.
    """
    rig = values["test_circuit"]
    qn = spool_valve.compensated_flow(values["valve"], throttle)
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
    return sweep_chart(build, sweep_inputs, values, areas)
