"""Single-stage pressure relief valve, spool type (chapter section 2.7, Eq. 2.61-2.74).

The spool of diameter D is pushed open by the inlet pressure p1 acting on its end
(through the damping chamber p2) against a spring kj with pre-compression x0; it opens
the sharp control edge to tank (opening x). Pressures are relative to the tank, which
also drains the spring chamber.

Forces (Eq. 2.62-2.66), spool mass neglected as the chapter does after Eq. 2.71::

    Fa + Fj + Fr = Fpd                                  (2.62), Fa = m x'' ~ 0 (2.66)
    Fj  = kj x + kj x0                                  (2.63)
    Fr  = 2 Cd pi D x cos(theta) p1                     (2.64)  flow force, closing
    Fpd = p2 pi D^2/4                                   (2.65)  p2: damping chamber

Flows (Eq. 2.67-2.68)::

    Q1 = Cd pi D x sqrt(2 p1 / rho)                     (2.67)  main edge (Eq. 2.30 area)
    Q2 = Cd A_d step(p1 - p2) sqrt(2|p1 - p2|/rho) = pi D^2/4 x'   (2.68)

Eliminating p2 gives the spool velocity (Eq. 2.69-2.73)::

    rho pi^3 D^6 / (128 Cd^2 A_d^2) x'^2 step(x') + kj x + 2 Cd pi D x cos(theta) p1
        = p1 pi D^2/4 - kj x0                          (2.72)
    x' = step(f) sqrt(|f|),  f = 128 Cd^2 A_d^2 / (rho pi^3 D^6)
         * (p1 pi D^2/4 - kj x - kj x0 - 2 Cd pi D x cos(theta) p1)       (2.73-2.74)

Reading: the "3" and "6" of Eq. 2.71-2.73 are the exponents of pi^3 D^6 (from
(pi D^2/4)^3 / 64 ... = pi^3 D^6 / 128 with rho/2); the flow force term carries
"cos(theta)", the jet angle of a sharp spool edge (69 deg classically). Eq. 2.73 is
evaluated as the damping orifice of Eq. 2.68 driven by the net force over the spool
area (:func:`damping.orifice_velocity`), with the Eq. 2.14 smoothing; a damping
piston (Eq. 2.50) may replace the orifice. The boundary 0 <= x <= x_max is enforced
on the velocity (:func:`damping.bounded_velocity`); p1 >= 0 belongs to the volume.

The cracking pressure (Eq. 2.72 at x = 0, x' = 0) is ``p_crack = kj x0 / (pi D^2/4)``,
which is how a datasheet's setting fixes x0 (:func:`preload_from_setting`).
"""

from __future__ import annotations

from hydrobench.model._jit import kernel
from hydrobench.model.components import spool_valve as sv

X_MAX, DP0 = sv.X_MAX, sv.DP0
pack, preload_from_setting = sv.pack, sv.preload_from_setting
"""The shared spool-valve layout (:mod:`spool_valve`)."""

SPEC = sv.spec("spool_diameter", "cracking pressure")
"""The valve section of a component file (config/components/relief_valve_spool.yaml)."""



@kernel
def main_flow(x: float, dp: float, p) -> float:
    """Q1 in m^3/s through the main edge at opening ``x`` m and p1 - p_tank ``dp`` Pa (2.67)."""
    return sv.edge_flow(x, dp, p)


@kernel
def spring_force(x: float, p) -> float:
    """Fj = kj (x + x0) in N (Eq. 2.63)."""
    return p[sv.SPRING] * (x + p[sv.PRELOAD])


@kernel
def net_force(x: float, dp: float, p) -> float:
    """Opening force p1 A - Fj - Fr in N that the damping must balance (Eq. 2.72)."""
    return dp * sv.end_area(p) - spring_force(x, p) - sv.flow_force(x, dp, p)


@kernel
def velocity(x: float, dp: float, p) -> float:
    """Spool velocity x' in m/s (Eq. 2.73-2.74), held at the stops 0 and x_max."""
    return sv.damped_velocity(net_force(x, dp, p), x, p)
