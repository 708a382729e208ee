"""Adapters that place the chapter-2 valve library (``components``) in the bench.

The component kernels take pressures relative to the tank; the bench's are absolute,
so every call here passes differences to the tank pressure (the accumulator's gas
law: to the atmosphere, as its precharge is gauge).

Relief valve on the supply (spool Eq. 2.61-2.74, poppet Eq. 2.31, 2.37-2.60): its
main flow Q1 replaces the static relief flow in the supply line's Eq. 2.23, its
opening x is a state with the massless-spool velocity of Eq. 2.73 (2.46 or 2.50).

Line component between the directional valve's port and the cylinder chamber:
the hose segment between the two is a node of volume V_n with its own pressure
p_n (Eq. 2.23)::

    dp_n/dt = Be/V_n (q_valve - q_c),   q_c: component flow from the node to the chamber

* counterbalance valve (Eq. 2.105-2.109): p1 = chamber (load side), p2 = p_n
  (valve side), pilot p3 = the opposite line's valve-side pressure; q_c = -Q1;
* 2-way flow control valve (Eq. 2.88-2.100, its intermediate volume eliminated by
  Eq. 2.95-2.96): meter-in with the inlet ps = p_n and the outlet p2 = chamber,
  meter-out the other way round.
"""

from __future__ import annotations

from hydrobench.model import layout as L
from hydrobench.model._jit import kernel
from hydrobench.model.components import counterbalance as cbv
from hydrobench.model.components import flow_control_2way as fc2
from hydrobench.model.components import relief_poppet, relief_spool


@kernel
def relief(model: int, x: float, dp: float, p):
    """(Q1 m^3/s, dx/dt m/s) of the dynamic relief valve at p_s - p_tank ``dp`` Pa."""
    block = p[L.PRV_BLOCK:L.PRV_BLOCK + L.PRV_SIZE]
    if model == L.PRV_SPOOL:
        return relief_spool.main_flow(x, dp, block), relief_spool.velocity(x, dp, block)
    return relief_poppet.main_flow(x, dp, block), relief_poppet.velocity(x, dp, block)


@kernel
def relief_max_opening(model: int, p) -> float:
    """x_max of the dynamic relief valve, m."""
    if model == L.PRV_SPOOL:
        return p[L.PRV_BLOCK + relief_spool.X_MAX]
    return p[L.PRV_BLOCK + relief_poppet.X_MAX]


@kernel
def line_component(base: int, x: float, p_node: float, p_chamber: float, p_pilot: float,
                   p_tank: float, p):
    """(q_c into the chamber m^3/s, dx/dt m/s) of the component of the line at ``base``."""
    kind = int(p[base + L.LINE_KIND])
    comp = p[base + L.LINE_COMP:base + L.LINE_COMP + L.LINE_COMP_SIZE]
    g_node = p_node - p_tank
    g_chamber = p_chamber - p_tank
    if kind == L.LINE_COUNTERBALANCE:
        g_pilot = p_pilot - p_tank
        q = -cbv.flow(x, g_chamber, g_node, comp)
        return q, cbv.velocity(x, g_chamber, g_node, g_pilot, comp)
    throttle = p[base + L.LINE_THROTTLE]
    if p[base + L.LINE_METER_OUT] != 0.0:
        q = -fc2.flow(x, throttle, g_chamber, g_node, comp)
        return q, fc2.velocity(x, throttle, g_chamber, g_node, comp)
    return (fc2.flow(x, throttle, g_node, g_chamber, comp),
            fc2.velocity(x, throttle, g_node, g_chamber, comp))


@kernel
def line_max_opening(base: int, p) -> float:
    """x_max of the component of the line at ``base``, m."""
    if int(p[base + L.LINE_KIND]) == L.LINE_COUNTERBALANCE:
        return p[base + L.LINE_COMP + cbv.X_MAX]
    return p[base + L.LINE_COMP + fc2.X_MAX]
