"""Two-way flow control valve with pressure compensator (chapter section 2.9, Eq. 2.88-2.100).

The supply ps flows through the compensator edge (spool of diameter D, opening x) into
the small intermediate volume p1 and on through the main (measuring) throttle At to the
outlet p2. The compensator spring and p2 push it open, p1 (through a damping orifice,
chamber p3) pushes it closed, so that p1 - p2, and with it Q1, stays nearly constant.
Pressures are relative to the tank.

Force balance of the compensator, mass neglected (Eq. 2.88-2.92)::

    Fpd + Fr - Fp2 - Fj = 0                                     (2.88)
    Fpd = p3 pi D^2/4,   Fr = 2 Cd pi D x cos(theta) (ps - p1)  (2.89-2.90)  closing
    Fp2 = p2 pi D^2/4,   Fj = kj (x0 - x)                       (2.91-2.92)  opening

Flows (Eq. 2.93-2.94)::

    Q1 = Cd pi D x step(ps - p1) sqrt(2|ps - p1|/rho)
       = Cd At step(p1 - p2) sqrt(2|p1 - p2|/rho)                          (2.93)
    Qd = Cd A_0 step(p3 - p1) sqrt(2|p3 - p1|/rho) = pi D^2/4 x'           (2.94)

Elimination of the small intermediate volume (the chapter's point: integrating p1 of a
tiny volume would be numerically stiff). With ``kx = Cd pi D x sqrt(2/rho)`` and
``kt = Cd At sqrt(2/rho)``, squaring Eq. 2.93 gives (Eq. 2.95-2.96)::

    p1 = (kx^2 ps + kt^2 p2) / (kx^2 + kt^2)                                (2.95)
    Q1 = kx kt / sqrt(kx^2 + kt^2) step(ps - p2) sqrt(|ps - p2|)            (2.96)

Reading: Eq. 2.96 is printed without the square root over kx^2 + kt^2; it follows
from Eq. 2.95: ps - p1 = kt^2 (ps - p2) / (kx^2 + kt^2) and Q1 = kx sqrt(ps - p1).

Damping pressure (Eq. 2.97) and spool velocity (Eq. 2.98-2.100)::

    p3 = p1 + rho pi^2 D^4 / (32 Cd^2 A_0^2) x'^2 step(x')                  (2.97)
    x' = step(f) sqrt(|f|),  f = 128 Cd^2 A_0^2 / (rho pi^3 D^6)
         * (kj (x0 - x) - 2 Cd pi D x cos(theta) (ps - p1) - pi D^2/4 (p1 - p2))  (2.100)

where the chapter substitutes p1 - p2 = rho Q1^2 / (2 Cd^2 At^2) (Eq. 2.99); Eq. 2.95
gives the same p1 and stays valid for reversed flow. Eq. 2.100 is evaluated as the
damping orifice driven by the net force (:func:`damping.orifice_velocity`).
Boundaries (chapter): 0 <= x <= x_max and p2 >= 0.

The compensator's set pressure drop at x = 0 is ``(p1 - p2)_set = kj x0 / (pi D^2/4)``.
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

SPEC = {**sv.spec("compensator_diameter", "compensator pressure drop"),
        "throttle_area": Param("area", "mm^2", positive=True)}
"""The valve section of a component file (config/components/flow_control_valve_2way.yaml)."""

COMPENSATOR_SPEC = sv.spec("compensator_diameter", "compensator pressure drop")
"""The compensator alone, the metering edge of a valve as its throttle
(config/components/valve_compensator.yaml, :mod:`hydrobench.model.compensator`)."""



@kernel
def edge_coefficients(x: float, throttle: float, p):
    """(kx, kt) in m^3/(s Pa^0.5) of the compensator edge and of the throttle At m^2."""
    root = math.sqrt(2.0 / p[sv.DENSITY])
    return p[sv.CD] * math.pi * p[sv.D] * max(x, 0.0) * root, p[sv.CD] * throttle * root


@kernel
def intermediate_pressure(x: float, throttle: float, ps: float, p2: float, p) -> float:
    """p1 in Pa between compensator and throttle (Eq. 2.95)."""
    kx, kt = edge_coefficients(x, throttle, p)
    total = kx * kx + kt * kt
    if total <= 0.0:
        return p2
    return (kx * kx * ps + kt * kt * p2) / total


@kernel
def flow(x: float, throttle: float, ps: float, p2: float, p) -> float:
    """Q1 in m^3/s through compensator and throttle in series (Eq. 2.96)."""
    kx, kt = edge_coefficients(x, throttle, p)
    total = kx * kx + kt * kt
    if total <= 0.0:
        return 0.0
    return turbulent_flow(kx * kt / math.sqrt(total), ps - p2, p[DP0])


@kernel
def net_force(x: float, throttle: float, ps: float, p2: float, p) -> float:
    """Opening force kj (x0 - x) - Fr - (p1 - p2) pi D^2/4 in N (Eq. 2.98, 2.100)."""
    p1 = intermediate_pressure(x, throttle, ps, p2, p)
    fr = sv.flow_force(x, ps - p1, p)
    return p[sv.SPRING] * (p[sv.PRELOAD] - x) - fr - (p1 - p2) * sv.end_area(p)


@kernel
def velocity(x: float, throttle: float, ps: float, p2: float, p) -> float:
    """Compensator velocity x' in m/s (Eq. 2.100), held at the stops 0 and x_max."""
    return sv.damped_velocity(net_force(x, throttle, ps, p2, p), x, p)
