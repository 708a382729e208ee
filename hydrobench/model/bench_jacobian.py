"""Analytic Jacobian df/dy of the valve-driven cylinder bench, compiled.

The integrator's Jacobian is otherwise taken by forward differences, one extra
:func:`hydrobench.model.bench.bench_rhs` per active state: five of the eight right-hand
sides of a RODAS3 step on the default bench, seven of ten on a crane with a
counterbalance valve (eight of eleven with its pilot damped). For the valve-driven
cylinder (ideal supply, Stribeck friction, first-order spool without ramp or hysteresis,
or an imposed spool, four-edge valve without compensator) with, per cylinder line,
nothing or a counterbalance valve behind its line node (its pilot direct or behind a
damping orifice), and a constant load or a load table, this module differentiates the
same equations in closed form:

* an imposed spool (``SPOOL_IMPOSED``, driven by a measured spool): U is the command, its
  column zero;
* valve edges: q = K(U) s(dp) sqrt|dp| (chapter Eq. 2.13-2.14), K(U) linear between
  the table's samples, so dK/dU is the slope of the sample interval U lies in (as a
  forward difference takes it); the edges see the port pressure, the chamber's or, with
  a line component, the line node's;
* cylinder chambers (Eq. 2.22-2.23): dp/dt = Be/V(x) (q - q_L -+ A v), V(x) linear,
  q the valve's flow or the line component's q_c;
* line node (Eq. 2.23, :mod:`hydrobench.model.placed`): dp_n/dt = Be/V_n (q_valve - q_c
  - q_pilot), q_pilot the flow the opposite line's damped pilot draws from it;
* counterbalance valve (Eq. 2.105-2.109): q_c = -Q1(x, p_chamber, p_n) and the poppet's
  velocity x'(x, p_chamber, p_n, p_pilot), p_pilot the opposite line's valve-side pressure
  or the damped pilot's state, whose Eq. 2.23 is fed through its orifice (Eq. 2.13-2.14);
  their partials in closed form in :mod:`hydrobench.model.line_jacobian`;
* motion (paper Eq. 7-8) with the slides' Stribeck friction
  F = (FC' + (FS - FC) exp(-(v/vs)^2)) tanh(v/v_sgn) + b v, FC' = FC + c_p (pA + pB - 2 p_atm),
  and a load table's Lagrange equation m(x) v' = F_hyd - F - F_load(x) - 1/2 m'(x) v^2
  (:mod:`hydrobench.model.load`);
* the running integrals (flows, leakage, compression V/Be dp of the chambers, the line
  nodes and the pilot volumes, work F v).

Where the equations switch branch within a difference step (a pressure held at its
floor, a piston near a stop, the spool at its limit, the counterbalance poppet at x_max or
at a kink of its stop band, the piston at a point of the load table)
:func:`core_jacobian` declines and the caller takes differences, so the iteration matrix
there is the one it always was. One exception on the benches with line components or a
load table: a piston resting on a stop, within half the contact tolerances of
``cylinder.acceleration`` and pushed into it by more than CONTACT_FORCE_MARGIN_N, is held
(dv/dt = 0 whatever the state nearby), so its row of dv/dt is zero; the forward
difference in x stepped 1e-9 m off the stop there, out of the contact, and took the jump
of the acceleration over 1e-9 m for a derivative. The crane of the fit benchmark rests on
a stop in 30 to 50 % of its steps. The plain cylinder bench keeps its differences there
(its results unchanged).
"""

from __future__ import annotations

import math

from hydrobench.model import layout as L
from hydrobench.model._jit import kernel
from hydrobench.model.cylinder import CONTACT_POSITION_TOL, CONTACT_SPEED_TOL
from hydrobench.model.line_jacobian import counterbalance_partials, table_partials
from hydrobench.model.load import table_load
from hydrobench.model.orifice import turbulent_partials
from hydrobench.model.supply import IDEAL
from hydrobench.model.valve import EDGE_SAMPLES, LAP_COLUMN, SPOOL_LIMIT_V, edge_coefficient

BRANCH_MARGIN_M = 1e-6
"""m: a piston this close to a stop may touch it within a difference step (the contact
test of ``cylinder.acceleration`` switches at 1e-9 m): differences there."""
CONTACT_FORCE_MARGIN_N = 1.0
"""N: a piston resting on a stop is held there while the net force pushes it into the
stop (``cylinder.acceleration``); this close to zero a difference step may free it."""
BRANCH_MARGIN_V = 1e-5
"""V: a spool this close to its +-10 V limit may reach it within a difference step."""

_COLUMNS = (L.X, L.V, L.PA, L.PB, L.U, L.PNA, L.XCA, L.PNB, L.XCB, L.PPA, L.PPB)
"""The states a bench of :func:`is_closed_form` may change (the others are inactive:
their columns are neither read nor written)."""
_QA, _QB, _LA, _LB, _PILOT_A, _PILOT_B = L.DU, L.Z, L.PS, L.QPC, L.X_PRV, L.V_ACC
"""Rows of ``jac`` that core_jacobian borrows for its gradients (of the valve's port flows,
the flows into the chambers, the flows the damped pilots of line A and line B draw): the
rates of these states are zero on a bench of :func:`is_closed_form`, so are their rows."""


@kernel
def is_core(p, edges) -> bool:
    """True for the plain cylinder bench (no line components, no load table), the core
    :func:`core_jacobian` was first written for."""
    return (is_closed_form(p, edges)
            and p[L.LINE_A + L.LINE_KIND] == L.LINE_NONE
            and p[L.LINE_B + L.LINE_KIND] == L.LINE_NONE
            and p[L.PILOT_K_A] == 0.0 and p[L.PILOT_K_B] == 0.0
            and p[L.LOAD_POINTS] == 0.0)


@kernel
def is_closed_form(p, edges) -> bool:
    """True for a bench whose Jacobian :func:`core_jacobian` computes (module docstring)."""
    kind_a = p[L.LINE_A + L.LINE_KIND]
    kind_b = p[L.LINE_B + L.LINE_KIND]
    return (p[L.DRIVE] == L.DRIVE_VALVE and p[L.ACTUATOR] == 0.0
            and p[L.SUPPLY_MODE] == IDEAL and p[L.FRICTION_MODEL] == 0.0
            and (p[L.SPOOL_IMPOSED] != 0.0 or (
                p[L.SPOOL_ORDER] == 1.0 and p[L.SPOOL_STUCK] == 0.0
                and p[L.RAMP_RATE] == 0.0 and p[L.HYSTERESIS] == 0.0))
            and (kind_a == L.LINE_NONE or kind_a == L.LINE_COUNTERBALANCE)
            and (kind_b == L.LINE_NONE or kind_b == L.LINE_COUNTERBALANCE)
            and (p[L.PILOT_K_A] == 0.0 or kind_a == L.LINE_COUNTERBALANCE)
            and (p[L.PILOT_K_B] == 0.0 or kind_b == L.LINE_COUNTERBALANCE)
            and p[L.VALVE_COMP_ON] == 0.0 and p[L.VALVE_COMP_DP] == 0.0
            and edges.shape[0] == 4)


@kernel
def edge_slope(u: float, edges, i: int, opens_positive: bool) -> float:
    """dK/dU of control edge ``i`` at spool ``u`` V (m^3/(s Pa^0.5 V)): the slope of
    :func:`hydrobench.model.valve.edge_coefficient`'s interval, zero outside the table."""
    lap = edges[i, LAP_COLUMN]
    shifted = u - lap if opens_positive else u + lap
    scale = (EDGE_SAMPLES - 1) / (2.0 * SPOOL_LIMIT_V)
    position = (shifted + SPOOL_LIMIT_V) / (2.0 * SPOOL_LIMIT_V) * (EDGE_SAMPLES - 1)
    if position < 0.0 or position >= EDGE_SAMPLES - 1:
        return 0.0
    j = int(position)
    return (edges[i, j + 1] - edges[i, j]) * scale



@kernel
def _friction_partials(v: float, p_sum: float, p):
    """The seal friction's Stribeck level, tanh(v / v_sgn), d F / dv and d F / d FC'
    (slides "Seal model"); ``p_sum`` = p_A + p_B - 2 p_atm (Pa), which loads the seal."""
    fs = p[L.FS]
    fc = p[L.FC] + p[L.FC_PRESSURE] * p_sum
    r = v / p[L.VS]
    bump = math.exp(-r * r)
    level = fc + (fs - fc) * bump
    t = math.tanh(v / p[L.V_SGN])
    df_dv = ((fs - fc) * bump * (-2.0 * r / p[L.VS]) * t
             + level * (1.0 - t * t) / p[L.V_SGN] + p[L.VISCOUS])
    df_dfc = (1.0 - bump) * t * p[L.FC_PRESSURE]
    return level, t, df_dv, df_dfc


@kernel
def _line_rows(jac, k_n: float, node: int, poppet: int, chamber: int, port_row: int,
               line_row: int, opposite_pilot_row: int, i_pilot: int, cb) -> None:
    """A counterbalance line's rows: its node's pressure (Eq. 2.23, ``k_n`` = beta / V,
    inflow the port's flow less the valve's and the opposite pilot's draw) and its
    poppet's velocity (Eq. 2.106, the partials ``cb`` of counterbalance_partials)."""
    for j in _COLUMNS:
        jac[node, j] = k_n * (jac[port_row, j] - jac[line_row, j]
                              - jac[opposite_pilot_row, j])
    jac[poppet, poppet] = cb[5]
    jac[poppet, chamber] += cb[6]
    jac[poppet, node] += cb[7]
    jac[poppet, i_pilot] += cb[8]


@kernel
def _pilot(k: float, y, i_pilot: int, source: float, i_source: int, dp0: float,
           p_min: float):
    """A line's pilot: (pressure, its state's index, the draw q, d q / d p_source, whether
    the closed form holds). Damped (``k`` != 0: the pilot volume's pressure, fed through
    the orifice from ``source``) or direct (the source itself, no draw)."""
    if k == 0.0:
        return source, i_source, 0.0, 0.0, True
    pilot = y[i_pilot]
    q, _, d = turbulent_partials(k, source - pilot, dp0)
    return pilot, i_pilot, q, d, not (pilot <= p_min and q < 0.0)

@kernel
def core_jacobian(y, u_in: float, p, edges, jac) -> bool:
    """Write df/dy of the bench into ``jac`` (N_STATE, N_DYN): the columns of the states
    such a bench may change (``_COLUMNS``), every row; False (``jac`` untouched) where the
    bench is not one of :func:`is_closed_form` or y is on a branch switch (module
    docstring): take differences there.

    The partials are computed first, then the flows' gradients are assembled in rows of
    ``jac`` that are zero on these benches (``_QA`` .. ``_PILOT_B``: spool rate, bristle,
    supply, ...; cleared again at the end) and combined by the chain rule."""
    if not is_closed_form(p, edges):
        return False
    if is_core(p, edges):
        return _plain_jacobian(y, u_in, p, edges, jac)
    x = y[L.X]
    v = y[L.V]
    p_a = y[L.PA]
    p_b = y[L.PB]
    imposed = p[L.SPOOL_IMPOSED] != 0.0
    u = min(max(u_in, -SPOOL_LIMIT_V), SPOOL_LIMIT_V) if imposed else y[L.U]
    stroke = p[L.STROKE]
    if abs(u) >= SPOOL_LIMIT_V - BRANCH_MARGIN_V:
        return False
    # a piston near a stop: differences, unless it rests on it (``stop`` 0 the lower, 1 the
    # upper; -1 free), held there within cylinder.acceleration's contact tolerances
    stop = -1
    if x <= BRANCH_MARGIN_M:
        if x > 0.5 * CONTACT_POSITION_TOL or v > 0.5 * CONTACT_SPEED_TOL:
            return False
        stop = 0
    elif x >= stroke - BRANCH_MARGIN_M:
        if x < stroke - 0.5 * CONTACT_POSITION_TOL or v < -0.5 * CONTACT_SPEED_TOL:
            return False
        stop = 1
    beta = p[L.BETA]
    p_min = p[L.P_MIN]
    p_s = y[L.PS]
    p_t = p[L.P_TANK]
    dp0 = p[L.DP0]
    area_a = p[L.AREA_A]
    area_b = p[L.AREA_B]
    leak_g = p[L.CYL_LEAK]
    cb_a = p[L.LINE_A + L.LINE_KIND] == L.LINE_COUNTERBALANCE
    cb_b = p[L.LINE_B + L.LINE_KIND] == L.LINE_COUNTERBALANCE
    # the valve's ports: the chambers, or the line nodes before a line component
    i_a = L.PNA if cb_a else L.PA
    i_b = L.PNB if cb_b else L.PB
    port_a = y[i_a]
    port_b = y[i_b]

    q_pa, dq_pa_k, d_pa = turbulent_partials(edge_coefficient(u, edges, 0, True),
                                             p_s - port_a, dp0)
    q_pb, dq_pb_k, d_pb = turbulent_partials(edge_coefficient(u, edges, 1, False),
                                             p_s - port_b, dp0)
    q_at, dq_at_k, d_at = turbulent_partials(edge_coefficient(u, edges, 2, False),
                                             port_a - p_t, dp0)
    q_bt, dq_bt_k, d_bt = turbulent_partials(edge_coefficient(u, edges, 3, True),
                                             port_b - p_t, dp0)
    du_pa = dq_pa_k * edge_slope(u, edges, 0, True)
    du_pb = dq_pb_k * edge_slope(u, edges, 1, False)
    du_at = dq_at_k * edge_slope(u, edges, 2, False)
    du_bt = dq_bt_k * edge_slope(u, edges, 3, True)
    q_a = q_pa - q_at
    q_b = q_pb - q_bt

    # pilots (bench.pilot): line A's from port B, line B's from port A, direct or damped;
    # d_pilot: d q_pilot / d p_source (and minus that / d p_pilot)
    k_a = p[L.PILOT_K_A] if cb_a else 0.0
    k_b = p[L.PILOT_K_B] if cb_b else 0.0
    pilot_a, i_pilot_a, q_pilot_a, d_pilot_a, ok_a = _pilot(k_a, y, L.PPA, port_b, i_b,
                                                             dp0, p_min)
    pilot_b, i_pilot_b, q_pilot_b, d_pilot_b, ok_b = _pilot(k_b, y, L.PPB, port_a, i_a,
                                                             dp0, p_min)
    if not (ok_a and ok_b):
        return False

    # flows into the chambers: the counterbalance valve's q_c = -Q1 (Eq. 2.107) with the
    # poppet's velocity (Eq. 2.106), or the port's flow less the opposite pilot's draw
    line_a = q_a - q_pilot_b
    cba = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    if cb_a:
        comp = p[L.LINE_A + L.LINE_COMP:L.LINE_A + L.LINE_COMP + L.LINE_COMP_SIZE]
        cba = counterbalance_partials(y[L.XCA], p_a - p_t, port_a - p_t, pilot_a - p_t,
                                      comp)
        line_a = -cba[0]
    line_b = q_b - q_pilot_a
    cbb = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, True)
    if cb_b:
        comp = p[L.LINE_B + L.LINE_COMP:L.LINE_B + L.LINE_COMP + L.LINE_COMP_SIZE]
        cbb = counterbalance_partials(y[L.XCB], p_b - p_t, port_b - p_t, pilot_b - p_t,
                                      comp)
        line_b = -cbb[0]
    if not (cba[9] and cbb[9]):
        return False

    v_a = p[L.V0_A] + area_a * x
    v_b = p[L.V0_B] + area_b * (stroke - x)
    leak = leak_g * (p_a - p_b)
    rate_a = beta / v_a * (line_a - leak - area_a * v)
    rate_b = beta / v_b * (line_b + leak + area_b * v)
    if (p_a <= p_min and rate_a < 0.0) or (p_b <= p_min and rate_b < 0.0):
        return False
    if cb_a and port_a <= p_min and q_a - line_a - q_pilot_b < 0.0:
        return False
    if cb_b and port_b <= p_min and q_b - line_b - q_pilot_a < 0.0:
        return False

    p_atm = p[L.P_ATM]
    effort = (p_a - p_atm) * area_a - (p_b - p_atm) * area_b
    level, t, df_dv, df_dfc = _friction_partials(v, p_a + p_b - 2.0 * p_atm, p)
    mass = p[L.MASS]
    dmass = 0.0
    net_x = 0.0
    net = 0.0
    if stop >= 0:
        # resting on a stop: held while the net force pushes it into the stop; within
        # CONTACT_FORCE_MARGIN_N of zero a difference step may free it
        if p[L.LOAD_POINTS] != 0.0:
            f_load = table_load(x, p)[0]
        else:
            f_load = p[L.LOAD] + p[L.LOAD_TIME]
        push = effort - (level * t + p[L.VISCOUS] * v) - f_load
        if (stop == 0 and push > -CONTACT_FORCE_MARGIN_N) or (
                stop == 1 and push < CONTACT_FORCE_MARGIN_N):
            return False
    elif p[L.LOAD_POINTS] != 0.0:
        # m(x) v' = F_hyd - F - F_load(x) - 1/2 m'(x) v^2 (model.load), m'' = 0
        f_load, f_load_x, mass, dmass, regular = table_partials(x, p)
        if not regular:
            return False
        net = effort - (level * t + p[L.VISCOUS] * v) - f_load - 0.5 * dmass * v * v
        net_x = -f_load_x

    # --- no decline below: write the columns -------------------------------------------
    for i in range(L.N_STATE):
        for j in _COLUMNS:
            jac[i, j] = 0.0
    # gradients of q_A, q_B (valve ports), of the pilots' draws, of the chambers' inflows
    jac[_QA, i_a] = -d_pa - d_at
    jac[_QA, L.U] = du_pa - du_at
    jac[_QB, i_b] = -d_pb - d_bt
    jac[_QB, L.U] = du_pb - du_bt
    if k_a != 0.0:
        jac[_PILOT_A, i_b] = d_pilot_a
        jac[_PILOT_A, L.PPA] = -d_pilot_a
    if k_b != 0.0:
        jac[_PILOT_B, i_a] = d_pilot_b
        jac[_PILOT_B, L.PPB] = -d_pilot_b
    if cb_a:
        jac[_LA, L.XCA] = -cba[1]
        jac[_LA, L.PA] = -cba[2]
        jac[_LA, L.PNA] = -cba[3]
    else:
        for j in _COLUMNS:
            jac[_LA, j] = jac[_QA, j] - jac[_PILOT_B, j]
    if cb_b:
        jac[_LB, L.XCB] = -cbb[1]
        jac[_LB, L.PB] = -cbb[2]
        jac[_LB, L.PNB] = -cbb[3]
    else:
        for j in _COLUMNS:
            jac[_LB, j] = jac[_QB, j] - jac[_PILOT_A, j]

    jac[L.X, L.V] = 1.0
    jac[L.V, L.V] = (-df_dv - dmass * v) / mass
    jac[L.V, L.PA] = (area_a - df_dfc) / mass
    jac[L.V, L.PB] = (-area_b - df_dfc) / mass
    jac[L.V, L.X] = net_x / mass - net * dmass / (mass * mass)
    if stop >= 0:
        # held on the stop: dv/dt = 0 throughout the contact (cylinder.acceleration)
        for j in _COLUMNS:
            jac[L.V, j] = 0.0
    jac[L.U, L.U] = 0.0 if imposed else -1.0 / p[L.SPOOL_TAU]
    # chamber A, B pressures (Eq. 2.22-2.23)
    ka = beta / v_a
    kb = beta / v_b
    for j in _COLUMNS:
        jac[L.PA, j] = ka * jac[_LA, j]
        jac[L.PB, j] = kb * jac[_LB, j]
    jac[L.PA, L.X] = -rate_a / v_a * area_a
    jac[L.PA, L.V] = -ka * area_a
    jac[L.PA, L.PA] = ka * (jac[_LA, L.PA] - leak_g)
    jac[L.PA, L.PB] = ka * (jac[_LA, L.PB] + leak_g)
    jac[L.PB, L.X] = rate_b / v_b * area_b
    jac[L.PB, L.V] = kb * area_b
    jac[L.PB, L.PA] = kb * (jac[_LB, L.PA] + leak_g)
    jac[L.PB, L.PB] = kb * (jac[_LB, L.PB] - leak_g)
    # line nodes (Eq. 2.23) and the counterbalance poppets' velocities (Eq. 2.106)
    if cb_a:
        _line_rows(jac, beta / p[L.LINE_A + L.LINE_VOLUME], L.PNA, L.XCA, L.PA, _QA, _LA,
                   _PILOT_B, i_pilot_a, cba)
    if cb_b:
        _line_rows(jac, beta / p[L.LINE_B + L.LINE_VOLUME], L.PNB, L.XCB, L.PB, _QB, _LB,
                   _PILOT_A, i_pilot_b, cbb)
    # damped pilots (Eq. 2.13-2.14 into Eq. 2.23)
    if k_a != 0.0:
        k_p = beta / p[L.PILOT_V_A]
        for j in _COLUMNS:
            jac[L.PPA, j] = k_p * jac[_PILOT_A, j]
    if k_b != 0.0:
        k_p = beta / p[L.PILOT_V_B]
        for j in _COLUMNS:
            jac[L.PPB, j] = k_p * jac[_PILOT_B, j]
    # running integrals: q_P, q_T, leakage, V/Be dp (compression), F v (work)
    jac[L.INT_QP, i_a] = -d_pa
    jac[L.INT_QP, i_b] = -d_pb
    jac[L.INT_QP, L.U] = du_pa + du_pb
    jac[L.INT_QT, i_a] = d_at
    jac[L.INT_QT, i_b] = d_bt
    jac[L.INT_QT, L.U] = du_at + du_bt
    jac[L.INT_LEAK, L.PA] = leak_g
    jac[L.INT_LEAK, L.PB] = -leak_g
    c_a = v_a / beta
    c_b = v_b / beta
    c_na = p[L.LINE_A + L.LINE_VOLUME] / beta if cb_a else 0.0
    c_nb = p[L.LINE_B + L.LINE_VOLUME] / beta if cb_b else 0.0
    c_pa = p[L.PILOT_V_A] / beta if k_a != 0.0 else 0.0
    c_pb = p[L.PILOT_V_B] / beta if k_b != 0.0 else 0.0
    for j in _COLUMNS:
        jac[L.INT_COMP_A, j] = (c_a * jac[L.PA, j] + c_na * jac[L.PNA, j]
                                + c_pb * jac[L.PPB, j])
        jac[L.INT_COMP_B, j] = (c_b * jac[L.PB, j] + c_nb * jac[L.PNB, j]
                                + c_pa * jac[L.PPA, j])
    jac[L.INT_COMP_A, L.X] += area_a / beta * rate_a
    jac[L.INT_COMP_B, L.X] -= area_b / beta * rate_b
    jac[L.INT_WORK, L.V] = effort
    jac[L.INT_WORK, L.PA] = area_a * v
    jac[L.INT_WORK, L.PB] = -area_b * v
    for i in (_QA, _QB, _LA, _LB, _PILOT_A, _PILOT_B):
        for j in _COLUMNS:
            jac[i, j] = 0.0
    if imposed:
        # the spool is the command, not a state: no row depends on y[U] (it is inactive)
        for i in range(L.N_STATE):
            jac[i, L.U] = 0.0
    return True


@kernel
def _plain_jacobian(y, u_in: float, p, edges, jac) -> bool:
    """:func:`core_jacobian` of the plain cylinder bench (:func:`is_core`): the columns
    X, V, PA, PB, U, every row; False (``jac`` untouched) on a branch switch. Kept apart
    from the general assembly, which costs twice its time on this bench."""
    x = y[L.X]
    v = y[L.V]
    p_a = y[L.PA]
    p_b = y[L.PB]
    imposed = p[L.SPOOL_IMPOSED] != 0.0
    u = min(max(u_in, -SPOOL_LIMIT_V), SPOOL_LIMIT_V) if imposed else y[L.U]
    stroke = p[L.STROKE]
    if (abs(u) >= SPOOL_LIMIT_V - BRANCH_MARGIN_V or x <= BRANCH_MARGIN_M
            or x >= stroke - BRANCH_MARGIN_M):
        return False
    beta = p[L.BETA]
    p_min = p[L.P_MIN]
    p_s = y[L.PS]
    p_t = p[L.P_TANK]
    dp0 = p[L.DP0]
    area_a = p[L.AREA_A]
    area_b = p[L.AREA_B]
    leak_g = p[L.CYL_LEAK]

    q_pa, dq_pa_k, d_pa = turbulent_partials(edge_coefficient(u, edges, 0, True), p_s - p_a,
                                             dp0)
    q_pb, dq_pb_k, d_pb = turbulent_partials(edge_coefficient(u, edges, 1, False), p_s - p_b,
                                             dp0)
    q_at, dq_at_k, d_at = turbulent_partials(edge_coefficient(u, edges, 2, False), p_a - p_t,
                                             dp0)
    q_bt, dq_bt_k, d_bt = turbulent_partials(edge_coefficient(u, edges, 3, True), p_b - p_t,
                                             dp0)
    du_pa = dq_pa_k * edge_slope(u, edges, 0, True)
    du_pb = dq_pb_k * edge_slope(u, edges, 1, False)
    du_at = dq_at_k * edge_slope(u, edges, 2, False)
    du_bt = dq_bt_k * edge_slope(u, edges, 3, True)

    v_a = p[L.V0_A] + area_a * x
    v_b = p[L.V0_B] + area_b * (stroke - x)
    leak = leak_g * (p_a - p_b)
    rate_a = beta / v_a * (q_pa - q_at - leak - area_a * v)
    rate_b = beta / v_b * (q_pb - q_bt + leak + area_b * v)
    if (p_a <= p_min and rate_a < 0.0) or (p_b <= p_min and rate_b < 0.0):
        return False

    p_atm = p[L.P_ATM]
    effort = (p_a - p_atm) * area_a - (p_b - p_atm) * area_b
    level, t, df_dv, df_dfc = _friction_partials(v, p_a + p_b - 2.0 * p_atm, p)
    mass = p[L.MASS]

    for i in range(L.N_STATE):
        for j in (L.X, L.V, L.PA, L.PB, L.U):
            jac[i, j] = 0.0
    jac[L.X, L.V] = 1.0
    jac[L.V, L.V] = -df_dv / mass
    jac[L.V, L.PA] = (area_a - df_dfc) / mass
    jac[L.V, L.PB] = (-area_b - df_dfc) / mass
    jac[L.U, L.U] = 0.0 if imposed else -1.0 / p[L.SPOOL_TAU]
    # chamber A, B pressures (Eq. 2.22-2.23); q_A = q_PA - q_AT, q_B = q_PB - q_BT
    ka = beta / v_a
    kb = beta / v_b
    jac[L.PA, L.X] = -rate_a / v_a * area_a
    jac[L.PA, L.V] = -ka * area_a
    jac[L.PA, L.PA] = ka * (-d_pa - d_at - leak_g)
    jac[L.PA, L.PB] = ka * leak_g
    jac[L.PA, L.U] = ka * (du_pa - du_at)
    jac[L.PB, L.X] = rate_b / v_b * area_b
    jac[L.PB, L.V] = kb * area_b
    jac[L.PB, L.PA] = kb * leak_g
    jac[L.PB, L.PB] = kb * (-d_pb - d_bt - leak_g)
    jac[L.PB, L.U] = kb * (du_pb - du_bt)
    # running integrals: q_P, q_T, leakage, V/Be dp (compression), F v (work)
    jac[L.INT_QP, L.PA] = -d_pa
    jac[L.INT_QP, L.PB] = -d_pb
    jac[L.INT_QP, L.U] = du_pa + du_pb
    jac[L.INT_QT, L.PA] = d_at
    jac[L.INT_QT, L.PB] = d_bt
    jac[L.INT_QT, L.U] = du_at + du_bt
    jac[L.INT_LEAK, L.PA] = leak_g
    jac[L.INT_LEAK, L.PB] = -leak_g
    for j in (L.X, L.V, L.PA, L.PB, L.U):
        jac[L.INT_COMP_A, j] = v_a / beta * jac[L.PA, j]
        jac[L.INT_COMP_B, j] = v_b / beta * jac[L.PB, j]
    jac[L.INT_COMP_A, L.X] += area_a / beta * rate_a
    jac[L.INT_COMP_B, L.X] -= area_b / beta * rate_b
    jac[L.INT_WORK, L.V] = effort
    jac[L.INT_WORK, L.PA] = area_a * v
    jac[L.INT_WORK, L.PB] = -area_b * v
    if imposed:
        # the spool is the command, not a state: no row depends on y[U] (it is inactive)
        for i in range(L.N_STATE):
            jac[i, L.U] = 0.0
    return True
