"""Counterbalance valve with pilot ratio (chapter section 2.11, Eq. 2.105-2.109).

A conical poppet (half-angle alpha) on a seat of diameter d holds the load pressure p1
of a cylinder line; p1 acts on the annulus A1 between the poppet diameter D and the
seat. The outlet p2 (to the directional valve) acts inside the seat, the spring
chamber (pressure p4) is joined to p2 through a damping orifice, and a pilot piston of
area A3 (pilot ratio A3/A1, 1.25..12 in the chapter's Fig. 72) opens the poppet with
the pilot pressure p3 from the opposite cylinder line. A check valve lets flow from
p2 to p1 (lifting) freely. Pressures are relative to the tank.

Force balance, mass neglected (Eq. 2.105)::

    Fpx + Fp1 + Ff = Fd + Fj                                            (2.105)
    Fpx = (p3 - p2) A3                     pilot piston, its back drained to p2
    Fp1 = p1 (A1 + A_diff)                 A1 = pi (D^2 - d^2)/4, A_diff of Eq. 2.41
    Ff  = 2 Cd A(x) cos(alpha) (p1 - p2)   flow force (Eq. 2.52, 2.54)
    Fd  = (p4 - p2) pi D^2/4 + p2 (A1 + A_diff)
    Fj  = kj (x0 + x)

Flows (Eq. 2.106-2.108)::

    Qd = Cd A_0 step(p4 - p2) sqrt(2|p4 - p2|/rho) = pi D^2/4 x'        (2.106)
    Q1 = Cd A(x) step(p1 - p2) sqrt(2|p1 - p2|/rho),  A(x) of Eq. 2.31  (2.107)
    p4 = p2 + rho pi^2 D^4 / (32 Cd^2 A_0^2) x'^2 step(x')              (2.108-2.109)

so, as for the other pressure valves (the chapter: "the modelling is proceeded as
previously"), ``x' = Q_d(dp = F/(pi D^2/4)) / (pi D^2/4)`` with
``F = (p1 - p2)(A1 + A_diff) + (p3 - p2) A3 + Ff - kj (x0 + x)``.

Reading (the symbols of Eq. 2.105-2.109 are badly garbled): every area other than
A1 and A3 is taken as balanced between p2 and the spring chamber, so only A1 (load),
A3 (pilot) and the damping chamber carry pressure differences; the ring A_diff passes
from p2 to p1 as the poppet lifts (Eq. 2.39-2.41), and the flow force Ff stands on the
opening side as Eq. 2.105 prints it. Both opening-proportional terms make the hydraulic
spring negative, kh = -(1 + 2 Cd) pi d sin(alpha) cos(alpha) (p1 - p2), so the spring
must satisfy kj > |kh| at the highest load pressure for a stable valve
(:func:`hydraulic_spring`). The check valve (``check_k``, a turbulent orifice open for
p2 > p1) is an addition for lifting; the chapter gives no equation for it.

Opening condition with the valve closed: ``p1 A1 + p3 A3 - p2 (A1 + A3) > kj x0``; the
setting (cracking pressure without pilot or back pressure) is ``kj x0 / A1``.
Boundaries 0 <= x <= x_max.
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
POPPET = 1       # poppet (damping chamber) diameter D, m
ALPHA = 2        # cone half-angle, rad
CD = 3           # discharge coefficient, -
PILOT_AREA = 4   # A3, m^2
SPRING = 5       # kj, N/m
PRELOAD = 6      # x0, m
DAMPING = 7      # damping.ORIFICE or damping.PISTON
K_DAMP = 8       # m^3/(s Pa^0.5)
C_DAMP = 9       # N s/m
X_MAX = 10       # m
DENSITY = 11     # kg/m^3
DP0 = 12         # Pa
DP0_DAMP = 13    # Pa
K_CHECK = 14     # check valve (p2 -> p1) K, m^3/(s Pa^0.5); 0 = none
N_PARAMS = 15

SPEC = {"seat_diameter": S.LENGTH,
        "poppet_diameter": S.LENGTH,
        "half_angle": Param("angle", "deg", positive=True),
        "pilot_ratio": S.COEFFICIENT,
        **valve_keys("cracking pressure without pilot or back pressure"), **damping.SPEC,
        "check_k": S.ORIFICE_OR_ZERO}
"""The valve section of a component file (config/components/counterbalance_valve.yaml)."""


@kernel
def load_area(seat: float, poppet: float) -> float:
    """A1 = pi (D^2 - d^2) / 4 in m^2, the area the load pressure opens."""
    return math.pi * (poppet * poppet - seat * seat) / 4.0


def preload_from_setting(setting: float, seat: float, poppet: float, spring: float) -> float:
    """x0 = p_set A1 / kj in m from the setting (cracking pressure, no pilot) in Pa."""
    return setting * load_area(seat, poppet) / spring


def pack(*, seat: float, poppet: float, half_angle: float, discharge_coefficient: float,
         pilot_area: float, spring: float, preload: float, damping_kind: int,
         damping_k: float = 0.0, damping_c: float = 0.0, max_opening: float, density: float,
         check_k: float = 0.0, dp0: float = DEFAULT_SMOOTHING_PA,
         dp0_damping: float = DEFAULT_SMOOTHING_PA) -> np.ndarray:
    """Parameter vector of the valve from SI values (angle in rad)."""
    p = np.zeros(N_PARAMS)
    p[SEAT], p[POPPET], p[ALPHA], p[CD] = seat, poppet, half_angle, discharge_coefficient
    p[PILOT_AREA], p[SPRING], p[PRELOAD] = pilot_area, spring, preload
    p[DAMPING], p[K_DAMP], p[C_DAMP] = damping_kind, damping_k, damping_c
    p[X_MAX], p[DENSITY], p[DP0], p[DP0_DAMP] = max_opening, density, dp0, dp0_damping
    p[K_CHECK] = check_k
    return p


def vector(valve: Mapping[str, Any]) -> np.ndarray:
    """The valve's parameter vector from its SI section (:data:`SPEC`)."""
    d, big, rho, cd, kj = (valve["seat_diameter"], valve["poppet_diameter"], valve["density"],
                           valve["discharge_coefficient"], valve["spring_rate"])
    damp = damping.arguments(valve, big, rho, cd)
    return pack(seat=d, poppet=big, half_angle=valve["half_angle"], discharge_coefficient=cd,
                pilot_area=valve["pilot_ratio"] * load_area(d, big), spring=kj,
                preload=preload_from_setting(valve["setting"], d, big, kj),
                damping_kind=damp["damping_kind"], damping_k=damp["damping_k"],
                damping_c=damp["damping_c"], max_opening=valve["max_opening"], density=rho,
                check_k=valve["check_k"], dp0=valve["smoothing"],
                dp0_damping=valve["damping_smoothing"])


@kernel
def flow(x: float, p1: float, p2: float, p) -> float:
    """Flow p1 -> p2 in m^3/s: the poppet (Eq. 2.107) less the check valve's reverse flow."""
    k = p[CD] * poppet_cone_area(x, p[SEAT], p[ALPHA]) * math.sqrt(2.0 / p[DENSITY])
    q = turbulent_flow(k, p1 - p2, p[DP0])
    if p2 > p1 and p[K_CHECK] > 0.0:
        q -= turbulent_flow(p[K_CHECK], p2 - p1, p[DP0])
    return q


@kernel
def net_force(x: float, p1: float, p2: float, p3: float, p) -> float:
    """Opening force F in N that the damping chamber must balance (Eq. 2.105, 2.109)."""
    a1 = load_area(p[SEAT], p[POPPET])
    a_diff = poppet_diff_area(x, p[SEAT], p[ALPHA])
    dp = p1 - p2
    ff = 2.0 * p[CD] * poppet_cone_area(x, p[SEAT], p[ALPHA]) * math.cos(p[ALPHA]) * dp
    return dp * (a1 + a_diff) + (p3 - p2) * p[PILOT_AREA] + ff - p[SPRING] * (p[PRELOAD] + x)


@kernel
def velocity(x: float, p1: float, p2: float, p3: float, p) -> float:
    """Poppet velocity x' in m/s (Eq. 2.106-2.109), held at the stops 0 and x_max."""
    area = math.pi * p[POPPET] * p[POPPET] / 4.0
    v = damping.spool_velocity(net_force(x, p1, p2, p3, p), int(p[DAMPING]), area,
                               p[K_DAMP], p[C_DAMP], p[DP0_DAMP])
    return damping.bounded_velocity(v, x, p[X_MAX])


def hydraulic_spring(dp: float, p: np.ndarray) -> float:
    """kh = -(1 + 2 Cd) pi d sin(a) cos(a) dp in N/m, the opening-proportional terms."""
    s = math.sin(p[ALPHA]) * math.cos(p[ALPHA])
    return -(1.0 + 2.0 * p[CD]) * math.pi * p[SEAT] * s * dp
