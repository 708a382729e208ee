"""Hydraulic motor (circuit 3): displacement, efficiencies, inertia, load.

Flow through the motor from line A to line B (slides "Including pump model"
figure, motor block ``V_rad``, ``eta_vol``, ``eta_hm``)::

    q_m = D w + G_leak (pA - pB)

with the leakage conductance chosen so that the volumetric efficiency at the
nominal point (speed w_n, pressure difference dp_n) is eta_vol::

    G_leak = D w_n (1/eta_vol - 1) / dp_n

Torque and motion::

    T = eta_hm D (pA - pB),    J dw/dt = T - B w - T_load

Output power and work (slides: ``P = T w``, ``W = integral P dt``): the power is
the shaft power T*w and its integral is kept as a state of the integrator.
The line pressures build up in the two hose volumes by Eq. 2.23.
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel


def displacement_per_radian(displacement_per_rev: float) -> float:
    """D in m^3/rad from a datasheet displacement in m^3/rev."""
    return displacement_per_rev / (2.0 * math.pi)


def leakage_conductance(displacement: float, nominal_speed: float, nominal_dp: float,
                        volumetric_efficiency: float) -> float:
    """G_leak in m^3/(s Pa) matching eta_vol at the nominal speed (rad/s) and dp (Pa)."""
    return displacement * nominal_speed * (1.0 / volumetric_efficiency - 1.0) / nominal_dp


@kernel
def motor_flow(w: float, p_a: float, p_b: float, displacement: float, leak: float) -> float:
    """Flow through the motor from A to B, m^3/s."""
    return displacement * w + leak * (p_a - p_b)


@kernel
def motor_torque(p_a: float, p_b: float, displacement: float, eta_hm: float) -> float:
    """Hydraulic torque on the shaft in N m."""
    return eta_hm * displacement * (p_a - p_b)
