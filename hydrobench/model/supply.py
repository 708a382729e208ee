"""Supply: ideal pressure source, fixed-displacement pump with relief valve, or the
slides' pressure-controlled pump.

Supply line pressure (pump modes), chapter Eq. 2.23::

    dpS/dt = Be/V_S (Q_pump - qP - Q_PRV)

Pressure relief valve (slides "Including pump model": the static curve q = f(p)),
linear above its cracking pressure, reaching ``q_full`` at ``p_full``::

    Q_PRV = K_PRV * max(pS - p_crack, 0),   K_PRV = q_full / (p_full - p_crack)

Fixed-displacement pump: Q_pump = eta_vol * D * n.

Pressure-controlled pump (slides "Pressure controlled pump", after Viersma),
either a first-order system or an integrator acting on the pressure error::

    tau dQ/dt = K_p (p_set - pS) - Q          (first order)
        dQ/dt = K_i (p_set - pS)               (integrator)

with the delivered flow limited to 0 <= Q <= Q_max.
"""

from __future__ import annotations

from hydrobench.model._jit import kernel

IDEAL = 0
FIXED_PUMP = 1
PRESSURE_CONTROLLED = 2

FIRST_ORDER = 0
INTEGRATOR = 1


@kernel
def relief_flow(p_s: float, p_crack: float, gain: float) -> float:
    """Flow through the relief valve in m^3/s at supply pressure ``p_s`` Pa."""
    if p_s <= p_crack:
        return 0.0
    return gain * (p_s - p_crack)


@kernel
def pressure_controlled_rate(q: float, p_s: float, p_set: float, gain: float, tau: float,
                             dynamics: int, q_max: float) -> float:
    """dQ/dt of the pressure-controlled pump's delivery, m^3/s^2, held at its limits."""
    if dynamics == FIRST_ORDER:
        rate = (gain * (p_set - p_s) - q) / tau
    else:
        rate = gain * (p_set - p_s)
    if (q <= 0.0 and rate < 0.0) or (q >= q_max and rate > 0.0):
        return 0.0
    return rate
