"""Orifice flow: turbulent with the chapter's smoothing near zero, and laminar.

Turbulent orifice, chapter Eq. 2.12-2.13 (and the slides' K form)::

    q = K * step(dp) * sqrt(|dp|),     K = Cd * A * sqrt(2 / rho)

where ``step`` is the smoothing function of Eq. 2.14: -1 below -dp0, +1 above
+dp0 and the cubic ``-1 + a*xi**2*(3 - 2*xi)``, ``a = 2``,
``xi = (dp + dp0) / (2*dp0)`` between. It keeps dq/d(dp) finite at dp = 0, which
the plain sign function does not (chapter section 2.1.3). Recommended
dp0 = 1e4 Pa.

Laminar orifice (linear restrictor, slides' "hydraulic resistance")::

    q = dp / R = G * dp
"""

from __future__ import annotations

import math

from hydrobench.model._jit import kernel

DEFAULT_SMOOTHING_PA = 1.0e4
"""dp0 of Eq. 2.14, the chapter's recommended value (Pa)."""


@kernel
def smooth_step(dp: float, dp0: float) -> float:
    """Smoothed sign of ``dp`` (Eq. 2.14); ``dp`` and ``dp0`` in Pa."""
    if dp >= dp0:
        return 1.0
    if dp <= -dp0:
        return -1.0
    xi = (dp + dp0) / (2.0 * dp0)
    return -1.0 + 2.0 * xi * xi * (3.0 - 2.0 * xi)


@kernel
def turbulent_flow(k: float, dp: float, dp0: float) -> float:
    """Turbulent orifice flow in m^3/s (Eq. 2.13) for K in m^3/(s*Pa^0.5), dp in Pa."""
    return k * smooth_step(dp, dp0) * math.sqrt(abs(dp))


@kernel
def turbulent_partials(k: float, dp: float, dp0: float):
    """(q, dq/dK, dq/d(dp)) of the smoothed turbulent orifice q = K s(dp) sqrt|dp|
    (Eq. 2.13-2.14); dp in Pa, q in m^3/s."""
    root = math.sqrt(abs(dp))
    s = smooth_step(dp, dp0)
    if abs(dp) >= dp0:
        return k * s * root, s * root, k * 0.5 / root
    xi = (dp + dp0) / (2.0 * dp0)
    ds = (12.0 * xi - 12.0 * xi * xi) / (2.0 * dp0)
    slope = ds * root
    if dp != 0.0:
        slope += s * (0.5 / root if dp > 0.0 else -0.5 / root)
    return k * s * root, s * root, k * slope


@kernel
def laminar_flow(conductance: float, dp: float) -> float:
    """Laminar restrictor flow in m^3/s for a conductance in m^3/(s*Pa), dp in Pa."""
    return conductance * dp


def k_from_nominal(flow: float, pressure_drop: float) -> float:
    """K = q / sqrt(dp) of one control edge from a datasheet point (slides, "K10V").

    ``flow`` in m^3/s through the edge at ``pressure_drop`` Pa across it.
    """
    if flow < 0.0 or pressure_drop <= 0.0:
        raise ValueError("flow must be >= 0 and pressure_drop > 0")
    return flow / math.sqrt(pressure_drop)


def k_from_geometry(discharge_coefficient: float, area: float, density: float) -> float:
    """K = Cd * A * sqrt(2 / rho) (Eq. 2.12) for an area in m^2 and density in kg/m^3."""
    return discharge_coefficient * area * math.sqrt(2.0 / density)
