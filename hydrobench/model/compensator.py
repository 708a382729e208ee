"""The pressure-compensated valve's compensators as spools with their own dynamics.

A load-sensing (pre-compensated) proportional valve has a compensator upstream of each
metering edge P->A, P->B: a spool of diameter D, pushed open by its spring kj and the
sensed port (load) pressure p2, pushed closed by the pressure p1 between compensator and
metering edge, which reaches its end through a damping orifice. It is the chapter's
2-way flow control valve (section 2.9, Eq. 2.88-2.100) whose measuring throttle At is the
metering edge of the spool, K_PA(U) = Cd At sqrt(2/rho)::

    p1 = (kx^2 pP + kt^2 p2) / (kx^2 + kt^2)                       (2.95)
    Q  = kx kt / sqrt(kx^2 + kt^2) step(pP - p2) sqrt(|pP - p2|)   (2.96)
    F  = kj (x0 - x) - 2 Cd pi D x cos(theta) (pP - p1) - pi D^2/4 (p1 - p2)   (2.98)
    x' = Q_d(F / A_d) / A_d                 damping orifice (2.94, 2.100) or piston (2.50)

with kx = Cd pi D x sqrt(2/rho), kt = K(U) of the metering edge and x0 = dp_set pi D^2 /
(4 kj). At rest (x' = 0) the drop p1 - p2 over the metering edge is held near dp_set
(less the spring's and the flow force's share, kj x + Fr over pi D^2/4); with x at
x_max the supply margin is too small and the valve is the two orifices in series.

Where the static compensator of :func:`hydrobench.model.valve.valve_flows` is a flow
source while the margin allows it, this one is, for changes faster than its damping
lets it follow, an orifice: its flow falls as the port pressure rises, the damping the
plain meter-in edge gives a counterbalance valve's pilot line (docs/stability.md).
The return edges AT, BT and a tandem path are not compensated.
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel
from hydrobench.model.components import flow_control_2way as fc2
from hydrobench.model.components import spool_valve as sv
from hydrobench.model.orifice import turbulent_flow
from hydrobench.model.valve import edge_coefficient, port_flows


@kernel
def throttle_area(k: float, block) -> float:
    """At = K / (Cd sqrt(2/rho)) in m^2: the metering edge of coefficient ``k`` as the
    measuring throttle of Eq. 2.93 (the compensator's Cd and density)."""
    return k / (block[sv.CD] * math.sqrt(2.0 / block[sv.DENSITY]))


@kernel
def compensated_flows(u: float, p_p: float, p_a: float, p_b: float, p_t: float, edges,
                      dp0: float, x_a: float, x_b: float, block):
    """(qA, qB, qP, qT m^3/s, dx_a/dt, dx_b/dt m/s) of the valve with compensator spools
    at openings ``x_a``, ``x_b`` m; ``block`` is their spool_valve vector. Pressures in Pa
    (absolute; the compensator works on differences to the tank)."""
    at_a = throttle_area(edge_coefficient(u, edges, 0, True), block)
    at_b = throttle_area(edge_coefficient(u, edges, 1, False), block)
    g_p = p_p - p_t
    q_pa = fc2.flow(x_a, at_a, g_p, p_a - p_t, block)
    q_pb = fc2.flow(x_b, at_b, g_p, p_b - p_t, block)
    dx_a = fc2.velocity(x_a, at_a, g_p, p_a - p_t, block)
    dx_b = fc2.velocity(x_b, at_b, g_p, p_b - p_t, block)
    q_at = turbulent_flow(edge_coefficient(u, edges, 2, False), p_a - p_t, dp0)
    q_bt = turbulent_flow(edge_coefficient(u, edges, 3, True), p_b - p_t, dp0)
    q_a, q_b, q_p, q_t = port_flows(q_pa, q_pb, q_at, q_bt, u, p_p, p_t, edges, dp0)
    return q_a, q_b, q_p, q_t, dx_a, dx_b
