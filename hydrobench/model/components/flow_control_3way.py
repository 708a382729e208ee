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
from hydrobench.model.components import damping
from hydrobench.model.components.spool_valve import (  # noqa: F401 (the shared layout)
    C_DAMP,
    CD,
    DAMPING,
    DENSITY,
    DP0,
    DP0_DAMP,
    K_DAMP,
    N_PARAMS,
    PRELOAD,
    SPRING,
    THETA,
    X_MAX,
    D,
    pack,
    preload_from_setting,
)
from hydrobench.model.orifice import turbulent_flow


@kernel
def throttle_flow(throttle: float, p1: float, p2: float, p) -> float:
    """Q1 in m^3/s through the main throttle of area At m^2 (Eq. 2.102)."""
    return turbulent_flow(p[CD] * throttle * math.sqrt(2.0 / p[DENSITY]), p1 - p2, p[DP0])


@kernel
def bypass_flow(x: float, p1: float, p) -> float:
    """Qt in m^3/s through the compensator edge to tank (Eq. 2.103)."""
    k = p[CD] * math.pi * p[D] * max(x, 0.0) * math.sqrt(2.0 / p[DENSITY])
    return turbulent_flow(k, p1, p[DP0])


@kernel
def net_force(x: float, p1: float, p2: float, p) -> float:
    """Opening force (p1 - p2) A - kj (x0 + x) - Fr in N (Eq. 2.101)."""
    area = math.pi * p[D] * p[D] / 4.0
    fr = 2.0 * p[CD] * math.pi * p[D] * max(x, 0.0) * math.cos(p[THETA]) * p1
    return (p1 - p2) * area - p[SPRING] * (p[PRELOAD] + x) - fr


@kernel
def velocity(x: float, p1: float, p2: float, p) -> float:
    """Compensator velocity x' in m/s (Eq. 2.101), held at the stops 0 and x_max."""
    area = math.pi * p[D] * p[D] / 4.0
    v = damping.spool_velocity(net_force(x, p1, p2, p), int(p[DAMPING]), area, p[K_DAMP],
                               p[C_DAMP], p[DP0_DAMP])
    return damping.bounded_velocity(v, x, p[X_MAX])
