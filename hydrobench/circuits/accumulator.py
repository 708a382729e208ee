"""Test circuit of the bladder accumulator (chapter section 2.15, Eq. 2.23, 2.120-2.124).

A fixed pump (flow Qp, an input) with a relief valve feeds a line volume V_L to which the
accumulator and a consumer orifice k_c (an input) are connected::

    pL'    = Be / V_L (Qp - Q_acc - Q_relief - Q_c),   Q_c = k_c step(pL) sqrt|pL|   (2.23)
    V_oil' = Q_acc                                                              (2.121)

with Q_acc and p_gas of Eq. 2.120-2.124 and the relief valve's linear static curve of
``hydrobench.model.supply.relief_flow``. States: pL (gauge Pa), V_oil (m^3). Boundaries:
pL >= 0 and V_oil >= 0 (V_gas <= V_max, the chapter's boundary); a step past
V_oil = 0 is projected back with the line pressure corrected so that oil is conserved.
Charge (pump on, consumer shut), then discharge (pump off, consumer open).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import accumulator as acc
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import turbulent_flow
from hydrobench.model.supply import relief_flow
from hydrobench.model.volume import pressure_rate_bounded

BE = 0
V_LINE = 1
CRACK = 2
GAIN = 3
OFFSET = 4

STATES = ("p_line", "v_oil")
OUTPUTS = ("q_acc", "p_gas", "v_gas", "q_relief", "q_consumer", "q_pump")

SPEC = {
    "accumulator": acc.SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "line_volume": S.VOLUME, "pump_flow": S.FLOW_OR_ZERO,
        "relief_cracking": S.PRESSURE, "relief_full_flow": S.PRESSURE,
        "consumer_k": S.ORIFICE_OR_ZERO, "charge_until": S.DURATION, "duration": S.DURATION,
        "kappas": Param("list", "", columns=("number", "")),
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the pump line with accumulator (Eq. 2.23, 2.120-2.124)."""
    ap = p[OFFSET:]
    p_line = max(y[0], 0.0)
    v_oil = max(y[1], 0.0)
    q_pump = np.interp(t, tt, uu[0])
    k_c = np.interp(t, tt, uu[1])
    q_acc = acc.flow(p_line, v_oil, ap)
    q_relief = relief_flow(p_line, p[CRACK], p[GAIN])
    q_c = turbulent_flow(k_c, p_line, ap[acc.DP0])
    dy[0] = pressure_rate_bounded(p[BE], p[V_LINE], q_pump - q_acc - q_relief - q_c, 0.0,
                                  y[0], 0.0)
    dy[1] = q_acc
    p_gas, v_gas = acc.gas_pressure(v_oil, ap), acc.gas_volume(v_oil, ap)
    out[0], out[1], out[2], out[3], out[4], out[5] = q_acc, p_gas, v_gas, q_relief, q_c, q_pump


@kernel
def project(y, p) -> None:
    """V_oil >= 0 with the surplus put back into the line (oil conserved), then pL >= 0."""
    if y[1] < 0.0:
        y[0] += p[BE] * y[1] / p[V_LINE]
        y[1] = 0.0
    y[0] = max(y[0], 0.0)


def build(values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None) -> Circuit:
    """The circuit from the SI ``values`` of its file, starting empty (line at 0 bar, no
    oil in the accumulator)."""
    rig = values["test_circuit"]
    gain = rig["pump_flow"] / (rig["relief_full_flow"] - rig["relief_cracking"])
    params = np.concatenate(([rig["bulk_modulus"], rig["line_volume"], rig["relief_cracking"],
                              gain], acc.vector(values["accumulator"])))
    if inputs is None:
        q, k, switch = rig["pump_flow"], rig["consumer_k"], rig["charge_until"]
        inputs = input_table([(0.0, [q, 0.0]), (switch, [q, 0.0]), (switch, [0.0, k]),
                              (rig["duration"], [0.0, k])])
    return Circuit("accumulator", rhs, project, params, inputs[0], inputs[1], np.zeros(2),
                   np.array([1e5, 1e-5]), STATES, OUTPUTS,
                   {"p_line": (0.0, np.inf), "v_oil": (0.0, values["accumulator"]["volume"])})


def charge_discharge(values: dict[str, dict[str, Any]], kappa: float | None = None,
                     realtime: bool = False) -> Result:
    """Charge and discharge with the file's kappa or the one given."""
    if kappa is not None:
        values = {**values, "accumulator": {**values["accumulator"], "kappa": kappa}}
    circuit = build(values)
    duration = values["test_circuit"]["duration"]
    if realtime:
        return circuit.realtime(duration, every=5)
    return circuit.offline(duration, 2001, max_step=0.01)
