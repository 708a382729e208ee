"""Pilot operation by a proportional solenoid (chapter section 2.14, Eq. 2.113-2.119).

Coil of resistance R and inductance L driven by the voltage U (Eq. 2.113), force
proportional to the current (Eq. 2.114), spool of mass m on centring springs kj with
viscous damping kd (Eq. 2.115-2.116)::

    tau I' + I = U / R,   tau = L / R                 (2.113)
    Fs = Bp I                                          (2.114)
    Bp I = m x'' + kd x' + kj x                        (2.116)
    kd = 12 mu l A_d^2 / (pi d h^3)                    (2.116, laminar centred gap)

(the chapter's kd is Eq. 2.50's damping-piston coefficient with e = 0;
:func:`damping.piston_coefficient` computes it.) Neglecting the mass and the coil's
delay gives the first-order valve (Eq. 2.117-2.119)::

    Bp U / R = kd x' + kj x                            (2.117)
    x' = (Kv U - x) / tau_v,  Kv = Bp / (R kj),  tau_v = kd / kj      (2.118-2.119)

Reading: Eq. 2.118 prints ``x' = (Bp U / R - kj x) / kd``, the same thing; Eq. 2.119
names Kv "the inner amplification" (m/V) and tau_v the time constant.

A 4/3 valve has one solenoid per direction; they are lumped here as one signed coil
(U and I carry the sign of the direction), each with the same R, L and Bp. The
spool travel is limited to |x| <= x_max by exact inelastic stops, as the cylinder's
end stops in ``hydrobench.model.cylinder``: a spool at a stop and pushed into it stays.
"""

from __future__ import annotations

from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param

CONTACT_TOL = 1e-12
"""m: a spool this close to a stop counts as touching it."""

SPEC = {
    "resistance": Param("resistance", "ohm", positive=True),
    "inductance": Param("inductance", "mH", positive=True),
    "force_constant": Param("force_constant", "N/A", positive=True),
    "spool_mass": Param("mass", "kg", positive=True),
    "spring_rate": Param("stiffness", "N/mm", positive=True),
    "damping_diameter": S.LENGTH,
    "damping_gap": Param("length", "um", positive=True),
    "damping_length": S.LENGTH,
    "viscosity": Param("viscosity", "mPa*s", positive=True),
    "max_stroke": S.LENGTH,
}
"""The solenoid section of a component file (config/components/proportional_valve.yaml)."""


@kernel
def current_rate(i: float, u: float, resistance: float, inductance: float) -> float:
    """dI/dt in A/s of the coil (Eq. 2.113: tau I' + I = U/R, tau = L/R)."""
    return (u - resistance * i) / inductance


@kernel
def force(i: float, force_constant: float) -> float:
    """Solenoid force Fs = Bp I in N (Eq. 2.114)."""
    return force_constant * i


@kernel
def acceleration(x: float, v: float, fs: float, mass: float, kd: float, kj: float,
                 x_max: float) -> float:
    """x'' in m/s^2 by Eq. 2.116, zero while the spool rests on a stop pushed into it."""
    net = fs - kd * v - kj * x
    if x >= x_max - CONTACT_TOL and v >= 0.0 and net >= 0.0:
        return 0.0
    if x <= -x_max + CONTACT_TOL and v <= 0.0 and net <= 0.0:
        return 0.0
    return net / mass


@kernel
def first_order_rate(x: float, u: float, gain: float, tau: float) -> float:
    """x' = (Kv U - x) / tau_v in m/s of the simplified valve (Eq. 2.119)."""
    return (gain * u - x) / tau


def first_order_parameters(force_constant: float, resistance: float, kd: float,
                           kj: float) -> tuple[float, float]:
    """(Kv in m/V, tau_v in s) = (Bp/(R kj), kd/kj) of Eq. 2.118-2.119."""
    return force_constant / (resistance * kj), kd / kj


@kernel
def project_stops(y, i_x: int, i_v: int, x_max: float) -> None:
    """Put a spool that stepped past a stop back on it, its velocity into the stop zeroed."""
    if y[i_x] > x_max:
        y[i_x] = x_max
        if y[i_v] > 0.0:
            y[i_v] = 0.0
    elif y[i_x] < -x_max:
        y[i_x] = -x_max
        if y[i_v] < 0.0:
            y[i_v] = 0.0
