"""Damping of a valve's spool or poppet (chapter section 2.5, Eq. 2.42-2.50).

Sign convention: ``v`` > 0 moves the spool into the damping chamber (the chamber
shrinks), so the chamber pressure p_d rises above the pressure it is connected to.

Damping orifice (Eq. 2.42-2.46). The spool end of area A_d closes a chamber connected
through an orifice of area A_0 to the pressure p_c::

    F_d = p_d A_d                                                   (2.42)
    Q_d = Cd A_0 step(p_d - p_c) sqrt(2 |p_d - p_c| / rho) = A_d v  (2.43)
    p_d = p_c + rho/2 (A_d v / (Cd A_0))^2 step(v)                  (2.44-2.45)
    F_d = rho A_d^3 v^2 step(v) / (2 Cd^2 A_0^2) + p_c A_d          (2.46)

(Eq. 2.46 is printed with "3" and "2 2" where the exponents of A_d^3 and of
(2 Cd^2 A_0^2) belong; the dimensions fix them.) With ``K_0 = Cd A_0 sqrt(2/rho)``
the damping term is ``A_d^3 v|v| / K_0^2``.

The chapter's valve models neglect the spool mass (after Eq. 2.71), so the damping
pressure balances all other forces: (p_d - p_c) A_d = F, with F the net of the other
forces pushing the spool into the chamber. Inverting Eq. 2.43 gives the spool velocity
(the chapter's Eq. 2.73/2.74 ``x' = step(f) sqrt(|f|)``)::

    v = Q_d(dp = F / A_d) / A_d

:func:`orifice_velocity` applies Eq. 2.43 with the orifice's own smoothing step
(Eq. 2.14, width ``dp0``), which is the step(p_d - p_c) the chapter writes in Eq. 2.43,
so the velocity stays a smooth function of the force; outside |F/A_d| < dp0 it equals
Eq. 2.73 exactly.

Damping piston (Eq. 2.47-2.50): a piston of diameter d_p and area A_d in a bore with
radial clearance h, gap length l, eccentricity e, oil viscosity mu. The eccentric
annular gap passes (Eq. 2.48) ``Q_d = pi d_p h^3 (1 + 1.5 (e/h)^2) / (12 mu l) (p_d - p_c)
= A_d v``, so p_d = p_c + A_d v / G and (Eq. 2.49-2.50)::

    F_d = p_c A_d + c v,     c = 12 mu l A_d^2 / (pi d_p h^3 (1 + 1.5 (e/h)^2))

The extraction lost the minus sign between Eq. 2.48 and 2.49; the damping force must
oppose the motion, which fixes ``+ c v``. With the mass neglected, v = F / c.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from hydrobench.model._jit import kernel
from hydrobench.model.components.spec import Param, Spec
from hydrobench.model.orifice import turbulent_flow

ORIFICE = 0
"""Damping code: turbulent damping orifice (Eq. 2.42-2.46)."""
PISTON = 1
"""Damping code: laminar damping piston (Eq. 2.47-2.50)."""

KINDS = {"orifice": ORIFICE, "piston": PISTON}
"""Damping names as written in the component files, to their codes."""

SPEC: Spec = {
    "damping": Param("choice", choices=("orifice", "piston"),
                     doc="damping orifice (Eq. 2.42-2.46) or damping piston (Eq. 2.47-2.50)"),
    "damping_diameter": Param("length", "mm", "diameter of the damped chamber or piston "
                              "(spool valves: the spool's own end if left out)",
                              positive=True, optional=True),
    "damping_orifice_diameter": Param("length", "mm", "damping orifice (orifice damping)",
                                      positive=True, optional=True),
    "damping_gap": Param("length", "um", "radial clearance h of the damping piston",
                         positive=True, optional=True),
    "damping_length": Param("length", "mm", "gap length l of the damping piston",
                            positive=True, optional=True),
    "damping_eccentricity": Param("length", "um", "eccentricity e of the damping piston",
                                  min=0.0, optional=True),
    "viscosity": Param("viscosity", "mPa*s", "dynamic viscosity of the oil (piston damping)",
                       positive=True, optional=True),
    "damping_smoothing": Param("pressure", "Pa", "dp0 of Eq. 2.14 for the damping orifice",
                               positive=True),
}
"""The damping keys every pressure-valve section shares."""


def orifice_coefficient(discharge_coefficient: float, diameter: float, density: float) -> float:
    """K_0 = Cd A_0 sqrt(2/rho) of a damping orifice of ``diameter`` m (Eq. 2.43)."""
    return discharge_coefficient * math.pi / 4.0 * diameter * diameter * math.sqrt(2.0 / density)


def piston_coefficient(area: float, diameter: float, gap: float, length: float,
                       eccentricity: float, viscosity: float) -> float:
    """c = 12 mu l A_d^2 / (pi d_p h^3 (1 + 1.5 (e/h)^2)) in N*s/m (Eq. 2.50).

    ``area`` A_d in m^2, ``diameter`` d_p, ``gap`` h, ``length`` l and ``eccentricity`` e
    in m, ``viscosity`` mu in Pa*s.
    """
    ratio = eccentricity / gap
    return (12.0 * viscosity * length * area * area
            / (math.pi * diameter * gap ** 3 * (1.0 + 1.5 * ratio * ratio)))


@kernel
def orifice_force(v: float, area: float, k0: float, p_c: float) -> float:
    """Damping-orifice force F_d = A_d^3 v|v| / K_0^2 + p_c A_d in N (Eq. 2.46)."""
    return area ** 3 * v * abs(v) / (k0 * k0) + p_c * area


@kernel
def orifice_velocity(force: float, area: float, k0: float, dp0: float) -> float:
    """Spool velocity in m/s at which the damping orifice balances ``force`` N.

    Eq. 2.43 solved for v with dp = F / A_d (the chapter's Eq. 2.73), smoothed by
    Eq. 2.14 over ``dp0`` Pa.
    """
    return turbulent_flow(k0, force / area, dp0) / area


@kernel
def piston_force(v: float, c: float, p_c: float, area: float) -> float:
    """Damping-piston force F_d = p_c A_d + c v in N (Eq. 2.50)."""
    return p_c * area + c * v


@kernel
def spool_velocity(force: float, kind: int, area: float, k0: float, c: float,
                   dp0: float) -> float:
    """Velocity in m/s of a massless spool damped by an orifice or a piston.

    ``force`` is the net of all other forces in N, positive into the damping chamber;
    ``kind`` is ORIFICE (uses ``area``, ``k0``, ``dp0``) or PISTON (uses ``c``).
    """
    if kind == PISTON:
        return force / c
    return orifice_velocity(force, area, k0, dp0)


STOP_BAND = 1e-6
"""m: width over which the velocity towards a stop fades to zero (see bounded_velocity)."""


@kernel
def bounded_velocity(v: float, x: float, x_max: float) -> float:
    """The velocity with the chapter's stroke boundary 0 <= x <= x_max enforced.

    At a stop the spool may leave it but not push further into it (the rule of the
    pressure boundary of Eq. 2.23 in ``volume.pressure_rate_bounded``). The velocity
    towards a stop fades linearly over the last STOP_BAND, so that the rate stays a
    continuous function of x: the Jacobian an implicit integrator takes at a closed
    valve then stays finite, and the valve neither chatters nor stalls the solver on
    its seat. Equilibria (v = 0) are unchanged.
    """
    if v < 0.0 and x < STOP_BAND:
        return v * max(x, 0.0) / STOP_BAND
    if v > 0.0 and x > x_max - STOP_BAND:
        return v * max(x_max - x, 0.0) / STOP_BAND
    return v


def arguments(values: Mapping[str, Any], default_diameter: float | None, density: float,
              discharge_coefficient: float, where: str = "valve") -> dict[str, float]:
    """Keyword arguments (damping_kind, area, damping_k, damping_c) of a valve's ``pack``
    from the SI damping keys of :data:`SPEC`; ``default_diameter`` m is the damped end's.

    Raises ValueError naming the keys the chosen damping lacks.
    """
    diameter = values.get("damping_diameter") or default_diameter
    if diameter is None:
        raise ValueError(f"{where}.damping_diameter is needed")
    area = math.pi * diameter * diameter / 4.0
    kind = KINDS[values["damping"]]
    if kind == ORIFICE:
        if values.get("damping_orifice_diameter") is None:
            raise ValueError(f"{where}.damping_orifice_diameter is needed for orifice damping")
        k0 = orifice_coefficient(discharge_coefficient, values["damping_orifice_diameter"],
                                 density)
        return {"damping_kind": kind, "area": area, "damping_k": k0, "damping_c": 0.0}
    needed = ("damping_gap", "damping_length", "viscosity")
    missing = [f"{where}.{k}" for k in needed if values.get(k) is None]
    if missing:
        raise ValueError(f"piston damping needs {', '.join(missing)}")
    c = piston_coefficient(area, diameter, values["damping_gap"], values["damping_length"],
                           values.get("damping_eccentricity") or 0.0, values["viscosity"])
    return {"damping_kind": kind, "area": area, "damping_k": 0.0, "damping_c": c}
