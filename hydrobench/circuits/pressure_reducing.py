"""Test system of the single-stage pressure reducing valve (chapter Fig. 59, Eq. 2.75-2.87).

Constant supply p1 (an input, stepped once), the valve (Eq. 2.81, 2.86), and the
secondary volume with a fixed orifice k1 and a consumer k2 (Eq. 2.75-2.76)::

    p2' = Be / V (Q1 - Qe1 - Qe2),   Qe1 = k1 sqrt(p2),   Qe2 = k2 sqrt(p2)     (2.75-2.76)

States: p2 (gauge Pa), x (m). Inputs: p1 (Pa), k2 (m^3/(s Pa^0.5), the consumer switched
by the directional valve, U1 = Qe2 of Fig. 62). Boundaries 0 <= x <= x_max, p2 >= 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table, outlet_volume
from hydrobench.model._jit import kernel
from hydrobench.model.components import pressure_reducing as prv
from hydrobench.model.components import spec as S
from hydrobench.model.components import spool_valve

BE = 0
VOLUME = 1
K1 = 2
OFFSET = 3

STATES = ("p2", "x")
OUTPUTS = ("q1", "qe1", "qe2", "p1", "k2")

SPEC = {
    "valve": prv.SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "volume": S.VOLUME, "supply_pressure": S.PRESSURE,
        "supply_step": S.PRESSURE, "load_k1": S.ORIFICE_OR_ZERO, "consumer_k2": S.ORIFICE_OR_ZERO,
        "k2_on": S.INSTANT_MS, "k2_off": S.INSTANT_MS, "supply_step_time": S.INSTANT_MS,
        "duration": S.DURATION_MS,
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the test system (Eq. 2.75-2.76 with Eq. 2.81, 2.86)."""
    vp = p[OFFSET:]
    p2 = max(y[0], 0.0)
    x = min(max(y[1], 0.0), vp[prv.X_MAX])
    p1 = np.interp(t, tt, uu[0])
    k2 = np.interp(t, tt, uu[1])
    q1 = prv.main_flow(x, p1, p2, vp)
    dy[0], qe1, qe2 = outlet_volume(p[BE], p[VOLUME], q1, p[K1], k2, y[0], vp[prv.DP0])
    dy[1] = prv.velocity(x, p1, p2, vp)
    out[0], out[1], out[2], out[3], out[4] = q1, qe1, qe2, p1, k2


@kernel
def project(y, p) -> None:
    """The boundaries p2 >= 0 and 0 <= x <= x_max after a step."""
    y[0] = max(y[0], 0.0)
    y[1] = min(max(y[1], 0.0), p[OFFSET + prv.X_MAX])


def default_inputs(rig: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 62's inputs: k2 switched on and off, then a step of the supply pressure."""
    ps, ps2, k2 = rig["supply_pressure"], rig["supply_step"], rig["consumer_k2"]
    return input_table([
        (0.0, [ps, 0.0]), (rig["k2_on"], [ps, 0.0]), (rig["k2_on"], [ps, k2]),
        (rig["k2_off"], [ps, k2]), (rig["k2_off"], [ps, 0.0]),
        (rig["supply_step_time"], [ps, 0.0]), (rig["supply_step_time"], [ps2, 0.0]),
        (rig["duration"], [ps2, 0.0])])


def build(values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None) -> Circuit:
    """The test circuit from the SI ``values`` of its file, starting empty (p2 = 0) with
    the spring holding the valve open."""
    valve, rig = values["valve"], values["test_circuit"]
    params = np.concatenate(([rig["bulk_modulus"], rig["volume"], rig["load_k1"]],
                             spool_valve.vector(valve)))
    tt, uu = default_inputs(rig) if inputs is None else inputs
    return Circuit("pressure_reducing_valve", rhs, project, params, tt, uu,
                   np.array([0.0, valve["max_opening"]]), np.array([1e5, 1e-5]), STATES,
                   OUTPUTS, {"p2": (0.0, np.inf), "x": (0.0, valve["max_opening"])})


def response(values: dict[str, dict[str, Any]], realtime: bool = False) -> Result:
    """The responses of p2, x and Q1 to Fig. 62's inputs, from rest."""
    circuit = build(values).settled(0.2)
    duration = values["test_circuit"]["duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 2001)
