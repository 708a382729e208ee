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

import math

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import damping
from hydrobench.model.orifice import DEFAULT_SMOOTHING_PA, turbulent_flow

D = 0            # spool diameter, m
CD = 1           # discharge coefficient of the main edge, -
THETA = 2        # jet angle of the flow force, rad
SPRING = 3       # spring constant kj, N/m
PRELOAD = 4      # spring pre-compression x0, m
DAMPING = 5      # damping.ORIFICE or damping.PISTON
K_DAMP = 6       # damping orifice K_0 = Cd A_d sqrt(2/rho), m^3/(s Pa^0.5)
C_DAMP = 7       # damping piston coefficient, N s/m
X_MAX = 8        # largest opening, m
DENSITY = 9      # oil density, kg/m^3
DP0 = 10         # smoothing of the main orifice (Eq. 2.14), Pa
DP0_DAMP = 11    # smoothing of the damping orifice (Eq. 2.14), Pa
N_PARAMS = 12


def preload_from_setting(setting: float, diameter: float, spring: float) -> float:
    """x0 = p_crack pi D^2 / (4 kj) in m from the cracking pressure in Pa (Eq. 2.72)."""
    return setting * math.pi * diameter * diameter / 4.0 / spring


def pack(*, diameter: float, discharge_coefficient: float, jet_angle: float, spring: float,
         preload: float, damping_kind: int, damping_k: float = 0.0, damping_c: float = 0.0,
         max_opening: float, density: float, dp0: float = DEFAULT_SMOOTHING_PA,
         dp0_damping: float = DEFAULT_SMOOTHING_PA) -> np.ndarray:
    """Parameter vector of the valve from SI values (angle in rad)."""
    p = np.zeros(N_PARAMS)
    p[D], p[CD], p[THETA], p[SPRING], p[PRELOAD] = (diameter, discharge_coefficient,
                                                    jet_angle, spring, preload)
    p[DAMPING], p[K_DAMP], p[C_DAMP] = damping_kind, damping_k, damping_c
    p[X_MAX], p[DENSITY], p[DP0], p[DP0_DAMP] = max_opening, density, dp0, dp0_damping
    return p


@kernel
def main_flow(x: float, dp: float, p) -> float:
    """Q1 in m^3/s through the main edge at opening ``x`` m and p1 - p_tank ``dp`` Pa (2.67)."""
    k = p[CD] * math.pi * p[D] * max(x, 0.0) * math.sqrt(2.0 / p[DENSITY])
    return turbulent_flow(k, dp, p[DP0])


@kernel
def spring_force(x: float, p) -> float:
    """Fj = kj (x + x0) in N (Eq. 2.63)."""
    return p[SPRING] * (x + p[PRELOAD])


@kernel
def flow_force(x: float, dp: float, p) -> float:
    """Fr = 2 Cd pi D x cos(theta) dp in N, closing (Eq. 2.64)."""
    return 2.0 * p[CD] * math.pi * p[D] * max(x, 0.0) * math.cos(p[THETA]) * dp


@kernel
def net_force(x: float, dp: float, p) -> float:
    """Opening force p1 A - Fj - Fr in N that the damping must balance (Eq. 2.72)."""
    area = math.pi * p[D] * p[D] / 4.0
    return dp * area - spring_force(x, p) - flow_force(x, dp, p)


@kernel
def velocity(x: float, dp: float, p) -> float:
    """Spool velocity x' in m/s (Eq. 2.73-2.74), held at the stops 0 and x_max."""
    area = math.pi * p[D] * p[D] / 4.0
    v = damping.spool_velocity(net_force(x, dp, p), int(p[DAMPING]), area, p[K_DAMP],
                               p[C_DAMP], p[DP0_DAMP])
    return damping.bounded_velocity(v, x, p[X_MAX])
