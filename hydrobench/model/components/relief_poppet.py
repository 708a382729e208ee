"""Single-stage pressure relief valve, conical poppet (chapter Eq. 2.31, 2.37-2.41, 2.51-2.60).

A conical poppet of half-angle alpha sits on a sharp seat edge of diameter d; the inlet
pressure p1 pushes it open against a spring km with pre-compression x0. Pressures are
relative to the tank, which also fills the spring chamber and the outlet.

Flow area and main flow (Eq. 2.31 with Eq. 2.13)::

    A(x) = pi x sin(alpha) (d - x/2 sin(2 alpha)),   Q1 = Cd A(x) sqrt(2 p1 / rho)

Pressure force (Eq. 2.37-2.41). Closed, p1 acts on the seat area and the outlet p2 on
the rest of the poppet (Eq. 2.37-2.38); open, the ring A_diff passes from p1 to p2
(Eq. 2.39-2.41), so with the spring chamber at p2 the net is::

    Fp = (p1 - p2) (pi d^2/4 - A_diff),   A_diff = pi d x sin(alpha) cos(alpha)   (2.53)

Flow reaction force of the jet leaving at the cone angle (Eq. 2.52, 2.54), closing::

    Fr = rho Q w cos(alpha),  w = sqrt(2 dp/rho)  =>  Fr = 2 Cd A(x) cos(alpha) dp

(Eq. 2.54 writes the small-lift area pi d x sin(alpha); the exact area of Eq. 2.31 is
used here so that force and flow use one area.)

Impulse flange (Eq. 2.57-2.59): a flange on the poppet turns the jet back and returns
the fraction epsilon (0..1) of the reaction force in the opening direction::

    Fi = epsilon 2 Cd A(x) cos(alpha) dp                  (2.59)

Force balance, spool mass neglected (Eq. 2.55-2.56 with Eq. 2.59)::

    Fp - Fr + Fi - km (x + x0) = F_damping

Effective spring (Eq. 2.51, 2.56, 2.60): the terms proportional to the opening::

    ke = km + kh,   kh = pi d sin(alpha) cos(alpha) p (1 + 2 Cd (1 - epsilon))

Reading: with epsilon = 0 this is the chapter's Eq. 2.56, kh = (2 Cd + 1) pi d sin cos p1.
Eq. 2.60's printed sign combination "(2Cd + 2Cd eps 1)" cannot be recovered from the
text (its minus signs are lost); the impulse force is taken, as section 2.16.3 states,
as opposing the reaction force, so the flange lowers kh by 2 Cd epsilon pi d sin cos p.

Damping: a damping piston (Eq. 2.47-2.50, Fig. 48) or a damping orifice (Eq. 2.42-2.46)
on a chamber of area A_d balances the net force (see ``damping``). Boundaries
0 <= x <= x_max as for the spool valve.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import damping
from hydrobench.model.components import spec as S
from hydrobench.model.components.geometry import poppet_cone_area, poppet_diff_area
from hydrobench.model.components.spec import Param, valve_keys
from hydrobench.model.orifice import DEFAULT_SMOOTHING_PA, turbulent_flow

SEAT = 0         # seat diameter d, m
ALPHA = 1        # cone half-angle, rad
CD = 2           # discharge coefficient, -
FLANGE = 3       # impulse-flange factor epsilon, 0..1
SPRING = 4       # km, N/m
PRELOAD = 5      # x0, m
DAMPING = 6      # damping.ORIFICE or damping.PISTON
DAMP_AREA = 7    # area of the damping chamber A_d, m^2
K_DAMP = 8       # damping orifice K_0, m^3/(s Pa^0.5)
C_DAMP = 9       # damping piston coefficient, N s/m
X_MAX = 10       # largest lift, m
DENSITY = 11     # kg/m^3
DP0 = 12         # Pa
DP0_DAMP = 13    # Pa
N_PARAMS = 14

SPEC = {"seat_diameter": S.LENGTH,
        "half_angle": Param("angle", "deg", positive=True),
        "flange_factor": Param("number", min=0.0, max=1.0),
        **valve_keys("cracking pressure"), **damping.SPEC}
"""The valve section of a component file (config/components/relief_valve_poppet.yaml)."""


def preload_from_setting(setting: float, seat: float, spring: float) -> float:
    """x0 = p_crack pi d^2 / (4 km) in m from the cracking pressure in Pa (Eq. 2.38)."""
    return setting * math.pi * seat * seat / 4.0 / spring


def pack(*, seat: float, half_angle: float, discharge_coefficient: float, flange: float,
         spring: float, preload: float, damping_kind: int, damping_area: float,
         damping_k: float = 0.0, damping_c: float = 0.0, max_opening: float,
         density: float, dp0: float = DEFAULT_SMOOTHING_PA,
         dp0_damping: float = DEFAULT_SMOOTHING_PA) -> np.ndarray:
    """Parameter vector of the valve from SI values (angle in rad)."""
    p = np.zeros(N_PARAMS)
    p[SEAT], p[ALPHA], p[CD], p[FLANGE] = seat, half_angle, discharge_coefficient, flange
    p[SPRING], p[PRELOAD] = spring, preload
    p[DAMPING], p[DAMP_AREA], p[K_DAMP], p[C_DAMP] = (damping_kind, damping_area, damping_k,
                                                      damping_c)
    p[X_MAX], p[DENSITY], p[DP0], p[DP0_DAMP] = max_opening, density, dp0, dp0_damping
    return p


def vector(valve: Mapping[str, Any]) -> np.ndarray:
    """The valve's parameter vector from its SI section (:data:`SPEC`)."""
    rho, cd, kj = valve["density"], valve["discharge_coefficient"], valve["spring_rate"]
    d = valve["seat_diameter"]
    damp = damping.arguments(valve, None, rho, cd)
    return pack(seat=d, half_angle=valve["half_angle"], discharge_coefficient=cd,
                flange=valve["flange_factor"], spring=kj,
                preload=preload_from_setting(valve["setting"], d, kj),
                damping_kind=damp["damping_kind"], damping_area=damp["area"],
                damping_k=damp["damping_k"], damping_c=damp["damping_c"],
                max_opening=valve["max_opening"], density=rho, dp0=valve["smoothing"],
                dp0_damping=valve["damping_smoothing"])


@kernel
def area(x: float, p) -> float:
    """Flow area A(x) in m^2 (Eq. 2.31)."""
    return poppet_cone_area(x, p[SEAT], p[ALPHA])


@kernel
def main_flow(x: float, dp: float, p) -> float:
    """Q1 in m^3/s at lift ``x`` m and p1 - p2 ``dp`` Pa (Eq. 2.31 with 2.13)."""
    k = p[CD] * area(x, p) * math.sqrt(2.0 / p[DENSITY])
    return turbulent_flow(k, dp, p[DP0])


@kernel
def pressure_force(x: float, dp: float, p) -> float:
    """Fp = dp (pi d^2/4 - A_diff) in N, opening (Eq. 2.38, 2.40-2.41)."""
    return dp * (math.pi * p[SEAT] * p[SEAT] / 4.0 - poppet_diff_area(x, p[SEAT], p[ALPHA]))


@kernel
def reaction_force(x: float, dp: float, p) -> float:
    """Fr = 2 Cd A(x) cos(alpha) dp in N, closing (Eq. 2.52, 2.54)."""
    return 2.0 * p[CD] * area(x, p) * math.cos(p[ALPHA]) * dp


@kernel
def net_force(x: float, dp: float, p) -> float:
    """Fp - Fr + Fi - km (x + x0) in N (Eq. 2.55-2.59)."""
    fr = reaction_force(x, dp, p)
    return pressure_force(x, dp, p) - fr + p[FLANGE] * fr - p[SPRING] * (x + p[PRELOAD])


@kernel
def velocity(x: float, dp: float, p) -> float:
    """Poppet velocity in m/s, held at the stops 0 and x_max (Eq. 2.46 or 2.50)."""
    v = damping.spool_velocity(net_force(x, dp, p), int(p[DAMPING]), p[DAMP_AREA],
                               p[K_DAMP], p[C_DAMP], p[DP0_DAMP])
    return damping.bounded_velocity(v, x, p[X_MAX])


def hydraulic_spring(dp: float, p: np.ndarray) -> float:
    """kh = pi d sin(a) cos(a) dp (1 + 2 Cd (1 - epsilon)) in N/m (Eq. 2.56, 2.60)."""
    s = math.sin(p[ALPHA]) * math.cos(p[ALPHA])
    return math.pi * p[SEAT] * s * dp * (1.0 + 2.0 * p[CD] * (1.0 - p[FLANGE]))
