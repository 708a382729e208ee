"""Test circuit of the 4/3 proportional valve: solenoid pilot, edge geometries, Cv model.

Ideal supply ps and tank, ports A and B into volumes V_A, V_B joined by a load orifice
k_L (a motor-like load)::

    pA' = Be / V_A (qA - qL),   pB' = Be / V_B (qB + qL),   qL = k_L step(pA - pB) sqrt|pA - pB|

Three valve models, all driven by the voltage U(t):

``SOLENOID``     coil, force and spool of Eq. 2.113-2.116 (states I, x, v) and the four
                 edges of :mod:`directional` with the file's geometries (Eq. 2.110-2.112,
                 triangular grooves Eq. 2.33); spool stops at +-x_max.
``FIRST_ORDER``  the simplified spool of Eq. 2.117-2.119 (x' = (Kv U - x)/tau_v) with the
                 same edges.
``CV``           the semi-empirical valve of Eq. 2.127-2.129 (U' = (U_in - U)/tau,
                 Q = Cv U sqrt(dp)), spool signal limited to +-10 V.

States: I (A), x (m), v (m/s), u (V), pA, pB (gauge Pa); a model leaves the states it
does not use at zero. Boundaries: |x| <= x_max, |u| <= 10 V, pA, pB >= 0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import damping, directional, semi_empirical, solenoid
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import turbulent_flow
from hydrobench.model.valve import SPOOL_LIMIT_V
from hydrobench.model.volume import pressure_rate_bounded

SOLENOID = 0
FIRST_ORDER = 1
CV = 2

VARIANT = 0
BE = 1
VA = 2
VB = 3
PS = 4
K_LOAD = 5
DENSITY = 6
DP0 = 7
R = 8
IND = 9
BP = 10
MASS = 11
KD = 12
KJ = 13
X_MAX = 14
KV = 15
TAU_V = 16
CV_COEF = 17
TAU = 18
OFFSET = 19      # the (4, 6) edge table follows, row by row

STATES = ("i", "x", "v", "u", "pa", "pb")
OUTPUTS = ("qa", "qb", "qp", "qt", "q_load", "u_in")

_CIRCUIT = {
    "bulk_modulus": S.BULK_MODULUS, "supply_pressure": S.PRESSURE, "volume_a": S.VOLUME,
    "volume_b": S.VOLUME, "load_k": S.ORIFICE,
    "steps": Param("table", columns=("time", "voltage")),
    "duration": S.DURATION_MS,
}
SPEC_SOLENOID = {"solenoid": solenoid.SPEC, "valve": directional.SPEC, "test_circuit": _CIRCUIT}
SPEC_CV = {"valve": semi_empirical.DIRECTIONAL_SPEC, "test_circuit": _CIRCUIT}
FILES = {SOLENOID: "proportional_valve", FIRST_ORDER: "proportional_valve",
         CV: "semi_empirical_directional"}
"""The component file of each variant's values."""


def damping_coefficient(sol: dict[str, Any]) -> float:
    """kd of Eq. 2.116 (the damping piston of Eq. 2.50 with e = 0), N*s/m."""
    d = sol["damping_diameter"]
    return damping.piston_coefficient(math.pi * d * d / 4.0, d, sol["damping_gap"],
                                      sol["damping_length"], 0.0, sol["viscosity"])


def parameters(variant: int, values: dict[str, dict[str, Any]]) -> np.ndarray:
    """The circuit's parameter vector (edge table appended) from SI values."""
    valve, rig = values["valve"], values["test_circuit"]
    p = np.zeros(OFFSET + 4 * directional.N_EDGE)
    p[VARIANT], p[BE], p[VA], p[VB] = (variant, rig["bulk_modulus"], rig["volume_a"],
                                       rig["volume_b"])
    p[PS], p[K_LOAD], p[DENSITY], p[DP0] = (rig["supply_pressure"], rig["load_k"],
                                            valve["density"], valve["smoothing"])
    if variant == CV:
        p[CV_COEF] = valve["nominal_flow"] / (valve["nominal_voltage"]
                                              * math.sqrt(valve["nominal_pressure_drop"]))
        p[TAU] = 1.0 / (2.0 * math.pi * valve["phase_lag_frequency"])
        return p
    sol = values["solenoid"]
    kd = damping_coefficient(sol)
    p[R], p[IND], p[BP], p[MASS] = (sol["resistance"], sol["inductance"],
                                    sol["force_constant"], sol["spool_mass"])
    p[KD], p[KJ], p[X_MAX] = kd, sol["spring_rate"], sol["max_stroke"]
    p[KV], p[TAU_V] = solenoid.first_order_parameters(sol["force_constant"], sol["resistance"],
                                                      kd, sol["spring_rate"])
    table = directional.edge_table([directional.edge_row_of(valve[f"edge_{n}"])
                                    for n in directional.EDGE_NAMES])
    p[OFFSET:] = table.ravel()
    return p


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the valve and its load (Eq. 2.113-2.119 or 2.127-2.129, Eq. 2.23)."""
    variant = int(p[VARIANT])
    u_in = np.interp(t, tt, uu[0])
    pa = max(y[4], 0.0)
    pb = max(y[5], 0.0)
    for k in range(4):
        dy[k] = 0.0
    if variant == CV:
        u = min(max(y[3], -SPOOL_LIMIT_V), SPOOL_LIMIT_V)
        qa, qb, qp, qt = semi_empirical.directional_flows(u, p[CV_COEF], p[PS], pa, pb, 0.0,
                                                          p[DP0])
        rate = semi_empirical.spool_rate(u_in, y[3], p[TAU])
        if (y[3] >= SPOOL_LIMIT_V and rate > 0.0) or (y[3] <= -SPOOL_LIMIT_V and rate < 0.0):
            rate = 0.0
        dy[3] = rate
    else:
        x = min(max(y[1], -p[X_MAX]), p[X_MAX])
        edges = p[OFFSET:].reshape((4, 6))
        qa, qb, qp, qt = directional.flows(x, p[PS], pa, pb, 0.0, edges, p[DENSITY], p[DP0])
        if variant == SOLENOID:
            dy[0] = solenoid.current_rate(y[0], u_in, p[R], p[IND])
            dy[1] = y[2]
            dy[2] = solenoid.acceleration(y[1], y[2], solenoid.force(y[0], p[BP]), p[MASS],
                                          p[KD], p[KJ], p[X_MAX])
        else:
            rate = solenoid.first_order_rate(y[1], u_in, p[KV], p[TAU_V])
            if (y[1] >= p[X_MAX] and rate > 0.0) or (y[1] <= -p[X_MAX] and rate < 0.0):
                rate = 0.0
            dy[1] = rate
    q_load = turbulent_flow(p[K_LOAD], pa - pb, p[DP0])
    dy[4] = pressure_rate_bounded(p[BE], p[VA], qa - q_load, 0.0, y[4], 0.0)
    dy[5] = pressure_rate_bounded(p[BE], p[VB], qb + q_load, 0.0, y[5], 0.0)
    out[0], out[1], out[2], out[3], out[4], out[5] = qa, qb, qp, qt, q_load, u_in


@kernel
def project(y, p) -> None:
    """Boundaries after a step: spool stops, |u| <= 10 V, pA, pB >= 0."""
    if int(p[VARIANT]) == CV:
        y[3] = min(max(y[3], -SPOOL_LIMIT_V), SPOOL_LIMIT_V)
    else:
        solenoid.project_stops(y, 1, 2, p[X_MAX])
    y[4] = max(y[4], 0.0)
    y[5] = max(y[5], 0.0)


def build(variant: int, values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None) -> Circuit:
    """The circuit from the SI ``values`` of FILES[variant] with the file's voltage steps,
    starting at rest with U = 0."""
    rig = values["test_circuit"]
    if inputs is None:
        points: list[tuple[float, list[float]]] = []
        for t, u in rig["steps"]:
            if points:
                points.append((t, points[-1][1]))
            points.append((t, [u]))
        points.append((rig["duration"], points[-1][1]))
        inputs = input_table(points)
    x_max = values["solenoid"]["max_stroke"] if variant != CV else 0.0
    return Circuit(["solenoid_valve", "first_order_valve", "cv_valve"][variant], rhs, project,
                   parameters(variant, values), inputs[0], inputs[1], np.zeros(6),
                   np.array([1e-2, 1e-5, 1e-3, 1e-2, 1e5, 1e5]), STATES, OUTPUTS,
                   {"x": (-x_max, x_max), "u": (-SPOOL_LIMIT_V, SPOOL_LIMIT_V),
                    "pa": (0.0, np.inf), "pb": (0.0, np.inf)})


def step_response(variant: int, values: dict[str, dict[str, Any]],
                  realtime: bool = False) -> Result:
    """The responses to the file's voltage steps."""
    circuit = build(variant, values)
    duration = values["test_circuit"]["duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 1601)
