"""Closed-form partials of the counterbalance valve, its damped pilot and the load table.

:func:`hydrobench.model.bench_jacobian.core_jacobian` assembles the bench's df/dy by the
chain rule from these pieces; each returns its values with their partial derivatives and
a flag ``regular``, False where the piece's equations switch branch within a difference
step (the caller then declines and the integrator takes differences, as before):

* counterbalance valve (Eq. 2.105-2.109, :mod:`hydrobench.model.components.counterbalance`):
  the poppet flow Q1 = K(x) s(p1 - p2) sqrt|p1 - p2| (Eq. 2.107, 2.13-2.14) with
  K(x) = Cd A(x) sqrt(2/rho), A(x) the cone area of Eq. 2.31, less the check valve's
  reverse flow; the net opening force F of Eq. 2.105 (linear in p1, p2, p3, with the
  ring A_diff of Eq. 2.41 and the flow force of Eq. 2.52, 2.54), the massless poppet's
  velocity x' = Q_d(F / A_d) / A_d through the damping orifice (Eq. 2.43, 2.106) or F / c
  of the damping piston (Eq. 2.50), faded towards its stops
  (:func:`hydrobench.model.components.damping.bounded_velocity`). All in closed form.
  At x = 0 exactly (a closed poppet, where the projection puts it) the derivatives in x
  are the ones into the open side, and at x = x_max exactly (held fully open) the ones
  beyond it (a zero velocity row), which is what the forward difference took there;
  within :data:`OPENING_MARGIN_M` below x_max and of the stop band's kinks, and inside
  the band where the velocity may change sign within a difference step, ``regular`` is
  False.
* damped pilot (Eq. 2.13-2.14 into the pilot volume's Eq. 2.23): the orifice flow and its
  slope, :func:`hydrobench.model.orifice.turbulent_partials`.
* load table (:mod:`hydrobench.model.load`): F_load(x) and m(x) piecewise linear, so
  dF/dx and dm/dx are the slopes of x's interval (zero beyond the ends) and d2m/dx2 = 0;
  within :data:`TABLE_MARGIN_M` of a table point (a kink) ``regular`` is False.
"""

from __future__ import annotations

import math

from hydrobench.model import layout as L
from hydrobench.model._jit import kernel
from hydrobench.model.components import counterbalance as cbv
from hydrobench.model.components import damping
from hydrobench.model.components.geometry import poppet_cone_area, poppet_diff_area
from hydrobench.model.load import table_load
from hydrobench.model.orifice import turbulent_partials

OPENING_MARGIN_M = 1e-9
"""m: a poppet this close to a kink of its bounded velocity (the stop band's edges at
STOP_BAND and x_max - STOP_BAND, and x_max) may cross it within a difference step (the
forward step of the opening is 1e-7 of max(x, 1e-4 m), at least 1e-11 m)."""
VELOCITY_MARGIN_PA = 100.0
"""Pa: inside a stop band the bounded velocity has a kink where the poppet's velocity
changes sign (F = 0); within this much of it, F / A_d, a pressure's difference step
(1e-7 of the pressure, some 35 Pa at 350 bar, times an area ratio near 1) may cross it."""
TABLE_MARGIN_M = 1e-6
"""m: a piston this close to a point of the load table may cross that kink within a
difference step (1e-7 of max(x, 1e-2 m))."""


@kernel
def counterbalance_partials(x: float, p1: float, p2: float, p3: float, comp):
    """(Q1, dQ1/dx, dQ1/dp1, dQ1/dp2, x', dx'/dx, dx'/dp1, dx'/dp2, dx'/dp3, regular) of
    the counterbalance valve ``comp`` (its own vector) at opening ``x`` m, load pressure
    ``p1``, valve-side ``p2`` and pilot ``p3`` (Pa relative to the tank); Q1 is
    :func:`counterbalance.flow`, x' :func:`counterbalance.velocity` (module docstring)."""
    seat = comp[cbv.SEAT]
    alpha = comp[cbv.ALPHA]
    cd = comp[cbv.CD]
    sin_a = math.sin(alpha)
    cos_a = math.cos(alpha)
    root = math.sqrt(2.0 / comp[cbv.DENSITY])
    area = poppet_cone_area(x, seat, alpha)
    # dA/dx (Eq. 2.31) and dA_diff/dx (Eq. 2.41), into the open side at x = 0
    if x >= 0.0:
        d_area = math.pi * sin_a * (seat - x * math.sin(2.0 * alpha))
        d_diff = math.pi * seat * sin_a * cos_a
    else:
        d_area = 0.0
        d_diff = 0.0
    dp = p1 - p2
    q, q_k, q_dp = turbulent_partials(cd * area * root, dp, comp[cbv.DP0])
    q_x = q_k * cd * d_area * root
    q_1 = q_dp
    q_2 = -q_dp
    if p2 > p1 and comp[cbv.K_CHECK] > 0.0:
        q_check, _, d_check = turbulent_partials(comp[cbv.K_CHECK], p2 - p1, comp[cbv.DP0])
        q -= q_check
        q_1 += d_check
        q_2 -= d_check

    # net opening force (Eq. 2.105, 2.109): linear in the pressures
    a1 = cbv.load_area(seat, comp[cbv.POPPET])
    a3 = comp[cbv.PILOT_AREA]
    force = cbv.net_force(x, p1, p2, p3, comp)
    c1 = a1 + poppet_diff_area(x, seat, alpha) + 2.0 * cd * area * cos_a
    f_x = dp * (d_diff + 2.0 * cd * d_area * cos_a) - comp[cbv.SPRING]
    f_1 = c1
    f_2 = -c1 - a3
    f_3 = a3
    # massless poppet behind its damping (Eq. 2.43, 2.106 or 2.50)
    chamber = math.pi * comp[cbv.POPPET] * comp[cbv.POPPET] / 4.0
    if int(comp[cbv.DAMPING]) == damping.PISTON:
        vel = force / comp[cbv.C_DAMP]
        v_f = 1.0 / comp[cbv.C_DAMP]
    else:
        q_d, _, q_d_dp = turbulent_partials(comp[cbv.K_DAMP], force / chamber,
                                            comp[cbv.DP0_DAMP])
        vel = q_d / chamber
        v_f = q_d_dp / (chamber * chamber)
    # the stroke boundary 0 <= x <= x_max (damping.bounded_velocity)
    band = damping.STOP_BAND
    x_max = comp[cbv.X_MAX]
    margin = OPENING_MARGIN_M
    regular = not (x_max - margin < x < x_max or abs(x - band) < margin
                   or abs(x - (x_max - band)) < margin)
    scale = 1.0
    scale_x = 0.0
    near_turn = abs(force) < VELOCITY_MARGIN_PA * chamber
    if x < band and (vel < 0.0 or near_turn):
        regular = regular and not near_turn
        scale = max(x, 0.0) / band
        scale_x = 1.0 / band
    elif x > x_max - band and (vel > 0.0 or near_turn):
        regular = regular and not near_turn
        scale = max(x_max - x, 0.0) / band
        # on the stop x_max (where the projection puts it) held open: the side x > x_max
        scale_x = 0.0 if x >= x_max else -1.0 / band
    v_x = v_f * f_x * scale + vel * scale_x
    return (q, q_x, q_1, q_2, vel * scale, v_x, v_f * f_1 * scale, v_f * f_2 * scale,
            v_f * f_3 * scale, regular)


@kernel
def table_partials(x: float, p):
    """(F_load N, dF/dx N/m, m kg, dm/dx kg/m, regular) of the packed load table
    (:func:`hydrobench.model.load.table_load`) at piston position ``x`` m; d2m/dx2 = 0."""
    force, mass, dmass = table_load(x, p)
    n = int(p[L.LOAD_POINTS])
    base, m = L.LOAD_TABLE, L.LOAD_MAX_POINTS
    regular = True
    slope = 0.0
    for j in range(n):
        if abs(x - p[base + j]) < TABLE_MARGIN_M:
            regular = False
        if j < n - 1 and p[base + j] < x <= p[base + j + 1]:
            slope = ((p[base + m + j + 1] - p[base + m + j])
                     / (p[base + j + 1] - p[base + j]))
    return force, slope, mass, dmass, regular
