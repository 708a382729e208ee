"""4/3 proportional directional valve as four control edges PA, PB, AT, BT.

Course slides "Directional control valve" to "Wiring the signals": each edge is a
turbulent orifice (``orifice.turbulent_flow``, chapter Eq. 2.13) whose
coefficient K depends on the spool position U (in volts, -10..+10 V) through the
3-point table built from the datasheet::

    U:            [-10 V, 0 V, +10 V]
    PA, BT:       [0,     K0,  K10]      (open for U > 0: P->A, B->T, extends)
    PB, AT:       [K10,   K0,  0  ]      (open for U < 0: P->B, A->T, retracts)

    K10 = q_nom / sqrt(dp_nom)           (40 l/min at 35 bar per edge at 10 V)
    K0  = q_leak / sqrt(dp_leak)         (0.45 l/min at 50 bar per edge at 0 V)

and the port flows combine as (slides "Flow rates in a proportional valve")::

    qA = qPA - qAT,  qB = qPB - qBT,  qP = qPA + qPB,  qT = qAT + qBT

Overlap (chapter Eq. 2.111-2.112) shifts an edge's characteristic by its lap
voltage: a positive overlap ``lap`` keeps the edge at its leakage level until
|U| exceeds ``lap`` (Eq. 2.111, Q = 0 up to x_d), a negative lap (underlap)
opens both edges of a port around centre (Eq. 2.112). Each edge has its own
K table and lap, so asymmetric valves are described edge by edge.

Spool dynamics: first order ``dU/dt = (U_in - U)/tau`` (chapter Eq. 2.127) or,
as an option, second order ``U'' = w^2 (U_in - U) - 2 zeta w U'``; the spool
position is limited to +-10 V after the dynamics (slides "Wiring the signals 2").
The time constant follows from the -45 deg frequency of the valve's Bode plot,
``tau = 1/(2 pi f_-45)`` (Eq. 2.128).
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel
from hydrobench.model.orifice import turbulent_flow

SPOOL_LIMIT_V = 10.0
"""The spool position in volts is limited to +-10 V (slides, "Wiring the signals 2")."""


@kernel
def edge_coefficient(u: float, k_neg: float, k_zero: float, k_pos: float, lap: float,
                     opens_positive: bool) -> float:
    """K of one control edge at spool position ``u`` V from its 3-point table.

    ``k_neg``, ``k_zero``, ``k_pos`` are K at -10 V, 0 V and +10 V in
    m^3/(s*Pa^0.5); ``lap`` (V) shifts the table away from centre for the edge's
    opening direction (positive = overlap, negative = underlap, Eq. 2.111-2.112).
    """
    shifted = u - lap if opens_positive else u + lap
    if shifted <= -SPOOL_LIMIT_V:
        return k_neg
    if shifted >= SPOOL_LIMIT_V:
        return k_pos
    if shifted < 0.0:
        return k_zero + (k_zero - k_neg) * shifted / SPOOL_LIMIT_V
    return k_zero + (k_pos - k_zero) * shifted / SPOOL_LIMIT_V


@kernel
def valve_flows(u: float, p_p: float, p_a: float, p_b: float, p_t: float, edges, dp0: float):
    """Port flows (qA, qB, qP, qT) in m^3/s of the four-edge valve at spool ``u`` V.

    ``edges`` is a (4, 4) array, one row per edge in the order PA, PB, AT, BT,
    holding (K at -10 V, K at 0 V, K at +10 V, lap V). Pressures in Pa.
    """
    k_pa = edge_coefficient(u, edges[0, 0], edges[0, 1], edges[0, 2], edges[0, 3], True)
    k_pb = edge_coefficient(u, edges[1, 0], edges[1, 1], edges[1, 2], edges[1, 3], False)
    k_at = edge_coefficient(u, edges[2, 0], edges[2, 1], edges[2, 2], edges[2, 3], False)
    k_bt = edge_coefficient(u, edges[3, 0], edges[3, 1], edges[3, 2], edges[3, 3], True)
    q_pa = turbulent_flow(k_pa, p_p - p_a, dp0)
    q_pb = turbulent_flow(k_pb, p_p - p_b, dp0)
    q_at = turbulent_flow(k_at, p_a - p_t, dp0)
    q_bt = turbulent_flow(k_bt, p_b - p_t, dp0)
    return q_pa - q_at, q_pb - q_bt, q_pa + q_pb, q_at + q_bt


@kernel
def spool_rates(u_in: float, u: float, du: float, order: int, tau: float, omega: float,
                zeta: float):
    """(dU/dt, dU'/dt) of the spool: first order (Eq. 2.127) or second order."""
    if order == 1:
        return (u_in - u) / tau, 0.0
    return du, omega * omega * (u_in - u) - 2.0 * zeta * omega * du


def edge_table(k_zero: float, k_full: float, opens_positive: bool, lap: float = 0.0) -> list[float]:
    """Row (K at -10 V, K at 0 V, K at +10 V, lap) of one edge from K0 and K10."""
    if opens_positive:
        return [0.0, k_zero, k_full, lap]
    return [k_full, k_zero, 0.0, lap]


def time_constant_from_phase45(frequency_hz: float) -> float:
    """Spool time constant tau = 1 / (2 pi f_-45) in s (chapter Eq. 2.128)."""
    if frequency_hz <= 0.0:
        raise ValueError("frequency must be > 0")
    return 1.0 / (2.0 * math.pi * frequency_hz)


def flow_coefficient_cv(flow: float, voltage: float, pressure_drop: float) -> float:
    """Semi-empirical Cv = Q / (U sqrt(dp)) in m^3/(s V Pa^0.5) (chapter Eq. 2.129)."""
    return flow / (voltage * math.sqrt(pressure_drop))


def flow_coefficient_ct(flow: float, pressure_drop: float) -> float:
    """Semi-empirical Ct = Q / sqrt(dp) in m^3/(s Pa^0.5) (chapter Eq. 2.125-2.126)."""
    return flow / math.sqrt(pressure_drop)
