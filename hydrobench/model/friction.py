"""Seal friction of the cylinder: the slides' static Stribeck model and LuGre.

Static model (slides "Seal model", "Realization of static friction model")::

    F = (FC' + (FS - FC) * exp(-(v/vs)^2)) * sgn*(v) + b*v,
    FC' = FC + c_p * (pA + pB - 2 p_atm)        (optional pressure dependence)

with ``sgn*(v) = tanh(v / v_sgn)``, the slides' "substitute for Sgn function":
it keeps the force continuous through v = 0 so the stiff integrator can step
through stiction; below the break-away force the piston creeps at roughly
``F * v_sgn / FS``.

Dynamic LuGre model (slides "Dynamic seal model LuGre model")::

    dz/dt = v - sigma0 * |v| * z / g(v),   g(v) = FC' + (FS - FC) exp(-(v/vs)^2)
    F     = sigma0 * z + sigma1 * dz/dt + b * v

``z`` is the mean bristle deflection (m); sigma0 (N/m) is the bristle stiffness,
sigma1 (N s/m) its damping.
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel

STRIBECK = 0
LUGRE = 1


@kernel
def stribeck_level(v: float, fs: float, fc: float, vs: float) -> float:
    """Magnitude g(v) = FC + (FS - FC) exp(-(v/vs)^2) of the Stribeck curve, N."""
    r = v / vs
    return fc + (fs - fc) * math.exp(-r * r)


@kernel
def stribeck_force(v: float, fs: float, fc: float, vs: float, b: float, v_sgn: float) -> float:
    """Static friction force opposing positive ``v`` (m/s), N."""
    return stribeck_level(v, fs, fc, vs) * math.tanh(v / v_sgn) + b * v


@kernel
def lugre(v: float, z: float, fs: float, fc: float, vs: float, b: float, sigma0: float,
          sigma1: float):
    """(F, dz/dt) of the LuGre model: friction force in N, bristle rate in m/s."""
    g = stribeck_level(v, fs, fc, vs)
    dz = v - sigma0 * abs(v) * z / g
    return sigma0 * z + sigma1 * dz + b * v, dz
