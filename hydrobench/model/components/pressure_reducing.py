"""Single-stage pressure reducing valve (chapter section 2.8, Eq. 2.75-2.87).

A spool of diameter D meters the flow from the supply p1 to the secondary side p2 with
a sharp edge (opening x). The spring pushes it open; the secondary pressure, led to the
spool end through a damping orifice (chamber pressure p3), pushes it closed. Pressures
are relative to the tank, which drains the spring chamber.

Forces, spool mass neglected (Eq. 2.77-2.80)::

    Fj - Fr - Fpd = 0                                  (2.77)
    Fj  = kj (x0 - x)          x0: spring compression at x = 0 (closed)   (2.78)
    Fr  = 2 Cd pi D x cos(theta) (p1 - p2)             (2.79)  closing
    Fpd = p3 pi D^2/4                                  (2.80)

Flows (Eq. 2.81-2.82)::

    Q1 = Cd pi D x step(p1 - p2) sqrt(2|p1 - p2|/rho)            (2.81)
    Qd = Cd A_0 step(p3 - p2) sqrt(2|p3 - p2|/rho) = pi D^2/4 x'  (2.82)

so (Eq. 2.83-2.86), opening the valve pushes the spool into the p3 chamber::

    p3 = p2 + rho/2 (pi D^2 x' / (4 Cd A_0))^2 step(x')                     (2.83)
    x' = step(f) sqrt(|f|),  f = 128 Cd^2 A_0^2 / (rho pi^3 D^6)
         * (kj (x0 - x) - 2 Cd pi D x cos(theta) (p1 - p2) - p2 pi D^2/4)    (2.86)

(Eq. 2.85 prints "64 Cd^2" where Eq. 2.86 has 128: 64 with the rho/2 factor written
apart; both are the damping term of Eq. 2.46.) Eq. 2.86 is evaluated as the damping
orifice of Eq. 2.82 driven by the net force (:func:`damping.orifice_velocity`).
Boundaries 0 <= x <= x_max; the secondary volume of the test system (Eq. 2.75) keeps
p2 >= 0.

The set pressure (Eq. 2.84 at x = 0, x' = 0) is ``p2_set = kj x0 / (pi D^2/4)``.
"""

from __future__ import annotations

from hydrobench.model._jit import kernel
from hydrobench.model.components import spool_valve as sv

X_MAX, DP0 = sv.X_MAX, sv.DP0
pack, preload_from_setting = sv.pack, sv.preload_from_setting
"""The shared spool-valve layout (:mod:`spool_valve`)."""

SPEC = sv.spec("spool_diameter", "secondary set pressure")
"""The valve section of a component file (config/components/pressure_reducing_valve.yaml)."""



@kernel
def main_flow(x: float, p1: float, p2: float, p) -> float:
    """Q1 in m^3/s from supply p1 to secondary p2 (Pa) at opening ``x`` m (Eq. 2.81)."""
    return sv.edge_flow(x, p1 - p2, p)


@kernel
def net_force(x: float, p1: float, p2: float, p) -> float:
    """Opening force kj (x0 - x) - Fr - p2 pi D^2/4 in N (Eq. 2.84)."""
    fr = sv.flow_force(x, p1 - p2, p)
    return p[sv.SPRING] * (p[sv.PRELOAD] - x) - fr - p2 * sv.end_area(p)


@kernel
def velocity(x: float, p1: float, p2: float, p) -> float:
    """Spool velocity x' in m/s (Eq. 2.86), held at the stops 0 and x_max."""
    return sv.damped_velocity(net_force(x, p1, p2, p), x, p)
