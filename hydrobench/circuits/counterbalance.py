"""Test circuits of the counterbalance valve (chapter section 2.11, Eq. 2.105-2.109).

``HELD``: the valve with its load and back pressures held (p1, p2 constant) and the
pilot pressure p3 ramped slowly; the opening x and the flow Q1 against p3 show where
the valve cracks, ``p3 = (kj x0 - (p1 - p2) A1) / A3 + p2``, and how it opens.

``CYLINDER``: the valve in the line of a vertical cylinder whose chamber (area A,
volume V0 + A z) holds the mass m (chapter Fig. 71, left); p2 is the tank::

    m v' = p1 A - m g - b v                       (end stops as hydrobench.model.cylinder)
    p1'  = Be / (V0 + A z) (-Q1 - A v)            (Eq. 2.23)

With p3 = 0 the load is held; a pilot pressure lowers it at a speed set by the
opening, and removing the pilot stops and holds it again. States: x (m), z (m),
v (m/s), p1 (gauge Pa). Input: p3 (Pa). Boundaries: 0 <= x <= x_max, p1 >= 0,
0 <= z <= stroke.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import counterbalance as cbv
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.cylinder import acceleration
from hydrobench.model.volume import pressure_rate_bounded

HELD = 0
CYLINDER = 1
GRAVITY = 9.81
"""m/s^2."""

VARIANT = 0
BE = 1
P1_HELD = 2
P2 = 3
AREA = 4
STROKE = 5
V0 = 6
MASS = 7
VISCOUS = 8
OFFSET = 9

STATES = ("x", "z", "v", "p1")
OUTPUTS = ("q1", "p3", "force")

SPEC = {
    "valve": cbv.SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "held_load_pressure": S.GAUGE_PRESSURE,
        "held_back_pressure": S.GAUGE_PRESSURE, "pilot_max": S.PRESSURE,
        "pilot_ramp_time": S.DURATION, "bore": S.LENGTH, "stroke": S.LENGTH,
        "dead_volume": S.VOLUME,
        "mass": Param("mass", "kg", positive=True),
        "viscous": Param("viscous", "N*s/m", min=0.0),
        "initial_position": Param("length", "mm", min=0.0),
        "lowering_pilot": S.GAUGE_PRESSURE,
        "hold_until": Param("time", "s", min=0.0),
        "pilot_rise": S.DURATION, "lower_until": S.DURATION, "duration": S.DURATION,
    },
}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the held-port test or of the cylinder holding its load."""
    vp = p[OFFSET:]
    x = min(max(y[0], 0.0), vp[cbv.X_MAX])
    p3 = np.interp(t, tt, uu[0])
    p2 = p[P2]
    if int(p[VARIANT]) == HELD:
        p1 = p[P1_HELD]
    else:
        p1 = max(y[3], 0.0)
    q1 = cbv.flow(x, p1, p2, vp)
    dy[0] = cbv.velocity(x, p1, p2, p3, vp)
    if int(p[VARIANT]) == HELD:
        dy[1] = 0.0
        dy[2] = 0.0
        dy[3] = 0.0
    else:
        area = p[AREA]
        net = p1 * area - p[MASS] * GRAVITY - p[VISCOUS] * y[2]
        dy[1] = y[2]
        dy[2] = acceleration(y[1], y[2], net, p[MASS], p[STROKE])
        volume = p[V0] + area * y[1]
        dy[3] = pressure_rate_bounded(p[BE], volume, -q1, area * y[2], y[3], 0.0)
    out[0], out[1], out[2] = q1, p3, cbv.net_force(x, p1, p2, p3, vp)


@kernel
def project(y, p) -> None:
    """Boundaries after a step: 0 <= x <= x_max, and for the cylinder p1 >= 0 and the
    end stops (oil in the chamber conserved, as ``cylinder.project_end_stops``)."""
    y[0] = min(max(y[0], 0.0), p[OFFSET + cbv.X_MAX])
    if int(p[VARIANT]) == HELD:
        return
    z = y[1]
    target = min(max(z, 0.0), p[STROKE])
    if target != z:
        volume = p[V0] + p[AREA] * target
        y[3] -= p[BE] * p[AREA] * (target - z) / volume
        y[1] = target
        if (target == 0.0 and y[2] < 0.0) or (target == p[STROKE] and y[2] > 0.0):
            y[2] = 0.0
    y[3] = max(y[3], 0.0)


def build(variant: int, values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None) -> Circuit:
    """The held-port test or the load circuit with the pilot profile of the file, from
    its SI ``values``."""
    valve, rig = values["valve"], values["test_circuit"]
    area = math.pi * rig["bore"] ** 2 / 4.0
    params = np.concatenate(([float(variant), rig["bulk_modulus"], rig["held_load_pressure"],
                              rig["held_back_pressure"] if variant == HELD else 0.0, area,
                              rig["stroke"], rig["dead_volume"], rig["mass"], rig["viscous"]],
                             cbv.vector(valve)))
    if variant == HELD:
        tt, uu = inputs or input_table([(0.0, [0.0]), (rig["pilot_ramp_time"],
                                                       [rig["pilot_max"]])])
        y0 = np.array([0.0, 0.0, 0.0, rig["held_load_pressure"]])
    else:
        hold, rise, until, pilot = (rig["hold_until"], rig["pilot_rise"], rig["lower_until"],
                                    rig["lowering_pilot"])
        tt, uu = inputs or input_table([(0.0, [0.0]), (hold, [0.0]), (hold + rise, [pilot]),
                                        (until, [pilot]), (until + rise, [0.0]),
                                        (rig["duration"], [0.0])])
        y0 = np.array([0.0, rig["initial_position"], 0.0, rig["mass"] * GRAVITY / area])
    return Circuit(f"counterbalance_{'held' if variant == HELD else 'cylinder'}", rhs, project,
                   params, tt, uu, y0, np.array([1e-5, 1e-3, 1e-3, 1e5]), STATES, OUTPUTS,
                   {"x": (0.0, valve["max_opening"]), "z": (0.0, rig["stroke"]),
                    "p1": (0.0, np.inf)})


def opening_curve(values: dict[str, dict[str, Any]]) -> Result:
    """Opening and flow against a slow pilot-pressure ramp, ports held."""
    rig = values["test_circuit"]
    return build(HELD, values).offline(rig["pilot_ramp_time"], 801, max_step=0.01)


def load_holding(values: dict[str, dict[str, Any]], realtime: bool = False) -> Result:
    """Hold, lower and hold again the cylinder's load (pilot profile of the file)."""
    circuit = build(CYLINDER, values)
    duration = values["test_circuit"]["duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 2001,
                                                                       max_step=0.005)
