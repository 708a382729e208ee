"""Three-way flow control valve (chapter section 2.10, Eq. 2.101-2.104).

The pump line p1 feeds the main (measuring) throttle At to the outlet p2; a compensator
spool (diameter D, opening x) bypasses the surplus flow from p1 to tank so that
p1 - p2 stays at the set pressure drop. p1 acts on the spool end (through a damping
orifice), p2 and the spring on the other. Pressures are relative to the tank.

The compensator is the relief valve of Eq. 2.73 with p2 added on the spring side
(Eq. 2.101)::

    x' = step(f) sqrt(|f|),  f = 128 Cd^2 A_0^2 / (rho pi^3 D^6)
         * ((p1 - p2) pi D^2/4 - kj x0 - kj x - 2 Cd pi D x cos(theta) p1)   (2.101)

Flows (Eq. 2.102-2.103)::

    Q1 = Cd At step(p1 - p2) sqrt(2|p1 - p2|/rho)     (2.102)  main throttle
    Qt = Cd pi D x sqrt(2 p1 / rho)                   (2.103)  compensator to tank

Eq. 2.101 is evaluated as the damping orifice driven by the net force
(:func:`damping.orifice_velocity`). The test system adds the pump line (Eq. 2.104,
``p1' = Be/V (Qp - Q1 - Qe - Qt)``) and the outlet volume (Eq. 2.75); boundaries
x >= 0 (and x <= x_max) and p1 >= 0.

The set pressure drop is ``(p1 - p2)_set = kj x0 / (pi D^2/4)``.
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel
from hydrobench.model.components import spool_valve as sv
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import turbulent_flow

X_MAX, DP0 = sv.X_MAX, sv.DP0
pack, preload_from_setting = sv.pack, sv.preload_from_setting
"""The shared spool-valve layout (:mod:`spool_valve`)."""

SPEC = {**sv.spec("compensator_diameter", "set pressure drop"),
        "throttle_area": Param("area", "mm^2", positive=True)}
"""The valve section of a component file (config/components/flow_control_valve_3way.yaml)."""



@kernel
def throttle_flow(throttle: float, p1: float, p2: float, p) -> float:
    """Q1 in m^3/s through the main throttle of area At m^2 (Eq. 2.102)."""
    return turbulent_flow(p[sv.CD] * throttle * math.sqrt(2.0 / p[sv.DENSITY]), p1 - p2,
                          p[DP0])


@kernel
def bypass_flow(x: float, p1: float, p) -> float:
    """Qt in m^3/s through the compensator edge to tank (Eq. 2.103)."""
    return sv.edge_flow(x, p1, p)


@kernel
def net_force(x: float, p1: float, p2: float, p) -> float:
    """Opening force (p1 - p2) A - kj (x0 + x) - Fr in N (Eq. 2.101)."""
    fr = sv.flow_force(x, p1, p)
    return (p1 - p2) * sv.end_area(p) - p[sv.SPRING] * (p[sv.PRELOAD] + x) - fr


@kernel
def velocity(x: float, p1: float, p2: float, p) -> float:
    """Compensator velocity x' in m/s (Eq. 2.101), held at the stops 0 and x_max."""
    return sv.damped_velocity(net_force(x, p1, p2, p), x, p)
