"""Pressure build-up in a volume, the dynamic continuity equation (chapter Eq. 2.23).

::

    dp/dt = Be / V * (sum(q_in) - sum(q_out) - dV/dt)

``Be`` is the effective bulk modulus (oil, hoses and entrained air together),
``V`` the instantaneous volume and ``dV/dt`` the rate of its geometric growth
(a moving piston, Eq. 2.22). The chapter's boundary ``p >= 0`` (absolute) is
enforced by :func:`pressure_rate_bounded`: at the lower bound the pressure may
not fall further (the fluid would cavitate), which is what keeps the integrator
from stalling there.
"""

from __future__ import annotations

from hydrobench.model._jit import kernel


@kernel
def pressure_rate(bulk_modulus: float, volume: float, net_inflow: float,
                  volume_rate: float) -> float:
    """dp/dt in Pa/s by Eq. 2.23; volume in m^3, flows and dV/dt in m^3/s."""
    return bulk_modulus / volume * (net_inflow - volume_rate)


@kernel
def pressure_rate_bounded(
    bulk_modulus: float,
    volume: float,
    net_inflow: float,
    volume_rate: float,
    pressure: float,
    min_pressure: float,
) -> float:
    """Eq. 2.23 with the boundary p >= min_pressure (absolute Pa)."""
    rate = bulk_modulus / volume * (net_inflow - volume_rate)
    if pressure <= min_pressure and rate < 0.0:
        return 0.0
    return rate


def first_order_time_constant(resistance: float, volume: float, bulk_modulus: float) -> float:
    """tau = R*V/Kf of a volume drained by a laminar restrictor (slides' exercise), s.

    The capacitance of the volume is C = V/Kf (m^3/Pa) and the system is the RC
    first-order lag p/q = R / (tau*s + 1).
    """
    return resistance * volume / bulk_modulus
