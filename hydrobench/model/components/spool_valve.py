"""Parameters shared by the chapter's spool-type pressure and flow valves.

The single-stage relief valve (Eq. 2.61-2.74), the pressure reducing valve
(2.75-2.87) and the compensators of the two- and three-way flow control valves
(2.88-2.104) are the same mechanism: a spool of diameter D against a preloaded
spring kj, a sharp main edge of discharge coefficient Cd with its flow force at
the jet angle, damped by an orifice (Eq. 2.42-2.46) or a piston (2.47-2.50), with
travel 0 <= x <= x_max. Their parameter vectors share this layout.
"""

from __future__ import annotations

import math

import numpy as np

from hydrobench.model.orifice import DEFAULT_SMOOTHING_PA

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
    """x0 = p_set pi D^2 / (4 kj) in m: the spring pre-compression balancing a set
    pressure (or pressure drop) ``setting`` Pa on the spool area at x = 0 (the relief
    valve's cracking pressure, Eq. 2.72; the reducing valve's p2, Eq. 2.84; the
    compensators' pressure drop, Eq. 2.93 and 2.101)."""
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
