"""Double-acting cylinder: chamber volumes, pressure build-up, motion, end stops.

Conventions: chamber A is the piston (cap) side, B the rod side; the position
x = 0 is fully retracted and grows as the piston extends (0 <= x <= stroke).
Pressures are absolute; the atmosphere acts on the rod's end.

Chamber volumes follow the piston (chapter Eq. 2.22)::

    V_A = V_A0 + A_A x,          V_B = V_B0 + A_B (S - x)

Pressure build-up, chapter Eq. 2.23 (and the paper's continuity equations (2))::

    dpA/dt = Be/V_A (qA - qL - A_A v),   dpB/dt = Be/V_B (qB + qL + A_B v)
    qL = G_L (pA - pB)                    (internal leakage A -> B)

Motion (paper Eq. 7-8 with friction and load)::

    m dv/dt = (pA - p_atm) A_A - (pB - p_atm) A_B - F_friction - F_load

End stops are inelastic and exact: a piston that reaches x = 0 or x = S stops
there (its velocity towards the stop is set to zero, the kinetic energy is
dissipated, never returned) and stays while the net force pushes into the stop.
The small step past the stop that an integrator step may take is projected back
with the chamber pressures corrected so that the oil in each chamber is
conserved (dp = -Be dV / V), see :func:`project_end_stops`.
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel


def piston_areas(bore: float, rod: float) -> tuple[float, float]:
    """(A_A, A_B) in m^2 of a cylinder with ``bore`` and ``rod`` diameters in m."""
    area_a = math.pi / 4.0 * bore * bore
    return area_a, math.pi / 4.0 * (bore * bore - rod * rod)


@kernel
def chamber_volumes(x: float, area_a: float, area_b: float, stroke: float, v0_a: float,
                    v0_b: float):
    """(V_A, V_B) in m^3 at piston position ``x`` m."""
    return v0_a + area_a * x, v0_b + area_b * (stroke - x)


@kernel
def hydraulic_force(p_a: float, p_b: float, p_atm: float, area_a: float, area_b: float) -> float:
    """Net pressure force on the piston in +x (extending) direction, N."""
    return (p_a - p_atm) * area_a - (p_b - p_atm) * area_b


CONTACT_POSITION_TOL = 1e-9
"""m: a piston this close to a stop counts as touching it (stage values of the
integrator scatter by rounding error around the stop)."""
CONTACT_SPEED_TOL = 1e-6
"""m/s: a piston pushed into the stop and slower than this is held there."""


@kernel
def acceleration(x: float, v: float, net_force: float, mass: float, stroke: float) -> float:
    """dv/dt in m/s^2, zero while the piston rests against a stop and is pushed into it."""
    if x <= CONTACT_POSITION_TOL and v <= CONTACT_SPEED_TOL and net_force <= 0.0:
        return 0.0
    if x >= stroke - CONTACT_POSITION_TOL and v >= -CONTACT_SPEED_TOL and net_force >= 0.0:
        return 0.0
    return net_force / mass


@kernel
def project_end_stops(y, i_x: int, i_v: int, i_pa: int, i_pb: int, i_ca: int, i_cb: int,
                      area_a: float, area_b: float, stroke: float, v0_a: float, v0_b: float,
                      bulk_modulus: float) -> None:
    """Put a piston that stepped past a stop back on it, conserving the chambers' oil.

    ``i_ca``/``i_cb`` index the running compression-volume integrals (V/Be dp) that
    the fluid balance uses; they take the pressure correction too.
    """
    x = y[i_x]
    if x < 0.0:
        target = 0.0
    elif x > stroke:
        target = stroke
    else:
        return
    shift = target - x
    v_a, v_b = chamber_volumes(target, area_a, area_b, stroke, v0_a, v0_b)
    dp_a = -bulk_modulus * area_a * shift / v_a
    dp_b = bulk_modulus * area_b * shift / v_b
    y[i_pa] += dp_a
    y[i_pb] += dp_b
    y[i_ca] += v_a / bulk_modulus * dp_a
    y[i_cb] += v_b / bulk_modulus * dp_b
    y[i_x] = target
    if (target == 0.0 and y[i_v] < 0.0) or (target == stroke and y[i_v] > 0.0):
        y[i_v] = 0.0
