"""Test circuit of the table restriction: a flow ramp into a volume drained through it.

::

    p' = Be / V (q_in - Q(p))           (Eq. 2.23)

with Q of :mod:`table_restriction`: ``TABLE`` the manufacturer's Q(dp) curve, ``KV`` the
Kv(opening) table at the opening given as the second input. State: p (gauge Pa).
Boundary p >= 0. In a slow ramp p follows the table's inverse, Q(p) = q_in.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components import table_restriction as tr
from hydrobench.model.components.spec import Param
from hydrobench.model.volume import pressure_rate_bounded

TABLE = 0
KV = 1

VARIANT = 0
BE = 1
VOLUME = 2
DENSITY = 3
DP0 = 4
N_ROWS = 5       # rows of the Q(dp) table
N_KV = 6         # rows of the Kv table
OFFSET = 7       # dp column, Q column, opening column, Kv column follow

STATES = ("p",)
OUTPUTS = ("q", "q_in", "opening")

SPEC = {
    "restriction": tr.SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "volume": S.VOLUME, "ramp_flow": S.FLOW,
        "ramp_time": S.DURATION,
        "kv_opening": Param("ratio", "%", min=0.0, max=1.0),
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the volume drained by the table restriction (Eq. 2.23)."""
    n, m = int(p[N_ROWS]), int(p[N_KV])
    dp_tab = p[OFFSET:OFFSET + n]
    q_tab = p[OFFSET + n:OFFSET + 2 * n]
    s_tab = p[OFFSET + 2 * n:OFFSET + 2 * n + m]
    kv_tab = p[OFFSET + 2 * n + m:OFFSET + 2 * n + 2 * m]
    pressure = max(y[0], 0.0)
    q_in = np.interp(t, tt, uu[0])
    opening = np.interp(t, tt, uu[1])
    if int(p[VARIANT]) == TABLE:
        q = tr.table_flow(pressure, dp_tab, q_tab, p[DP0])
    else:
        q = tr.kv_flow(opening, pressure, s_tab, kv_tab, p[DENSITY], p[DP0])
    dy[0] = pressure_rate_bounded(p[BE], p[VOLUME], q_in - q, 0.0, y[0], 0.0)
    out[0], out[1], out[2] = q, q_in, opening


@kernel
def project(y, p) -> None:
    """The boundary p >= 0 after a step."""
    y[0] = max(y[0], 0.0)


def parameters(variant: int, values: dict[str, dict[str, Any]]) -> np.ndarray:
    """The circuit's parameter vector with both tables appended (checked)."""
    res, rig = values["restriction"], values["test_circuit"]
    dp, q = tr.check_table(*zip(*res["flow_table"], strict=True), "flow_table")
    s, kv = tr.check_table(*zip(*res["kv_table"], strict=True), "kv_table")
    head = [float(variant), rig["bulk_modulus"], rig["volume"], res["density"],
            res["smoothing"], float(dp.size), float(s.size)]
    return np.concatenate((head, dp, q, s, kv))


def build(variant: int, values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None) -> Circuit:
    """The circuit from the SI ``values`` of its file with the file's flow ramp (and Kv
    opening), starting empty."""
    rig = values["test_circuit"]
    if inputs is None:
        s = rig["kv_opening"]
        inputs = input_table([(0.0, [0.0, s]), (rig["ramp_time"], [rig["ramp_flow"], s])])
    return Circuit(f"restriction_{'table' if variant == TABLE else 'kv'}", rhs, project,
                   parameters(variant, values), inputs[0], inputs[1], np.zeros(1),
                   np.array([1e5]), STATES, OUTPUTS, {"p": (0.0, np.inf)})


def ramp(variant: int, values: dict[str, dict[str, Any]], realtime: bool = False) -> Result:
    """The quasi-static flow ramp."""
    circuit = build(variant, values)
    duration = values["test_circuit"]["ramp_time"]
    return circuit.realtime(duration, every=10) if realtime else circuit.offline(duration, 801)
