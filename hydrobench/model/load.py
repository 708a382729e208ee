"""External load on the cylinder: a constant force, a table along the stroke, a mass.

The load opposes extension. Beside the constant ``F_0`` (``cylinder.load_force``) a table
of points (x_i, F_i) along the stroke adds a force that depends on the position, e.g. a
boom's gravity moment seen through its linkage at the cylinder; optionally the table
gives an equivalent mass m_i, the boom's inertia reduced to the rod, which then
replaces the constant mass. Between points both are linear, beyond the ends held::

    F_load(x, t) = F_0 + F_t(t) + s * F_tab(x)     (s: the table's scale, a fit handle;
                                                    F_t: the scenario's load stimulus)
    m(x)      = m_tab(x)   (or the constant m)

With the kinetic energy T = 1/2 m(x) v^2 Lagrange's equation of the piston is::

    m(x) v' + 1/2 m'(x) v^2 = F_hyd - F_friction - F_load(x)

(the slides' force balance m v' = sum F when m is constant). The table is packed into
the parameter vector at ``layout.LOAD_TABLE``; :func:`table_load` evaluates it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrobench.model import layout as L
from hydrobench.model._jit import kernel


def pack_table(p: np.ndarray, position: Sequence[float], force: Sequence[float],
               mass: Sequence[float] | None = None, scale: float = 1.0) -> None:
    """Write the load table (positions m increasing, forces N, masses kg) into ``p``."""
    n = len(position)
    if not 2 <= n <= L.LOAD_MAX_POINTS:
        raise ValueError(f"a load table needs 2 to {L.LOAD_MAX_POINTS} points, got {n}")
    if len(force) != n or (mass is not None and len(mass) != n):
        raise ValueError("the load table's columns must have the same length")
    if np.any(np.diff(position) <= 0.0):
        raise ValueError("the load table's positions must increase")
    base, m = L.LOAD_TABLE, L.LOAD_MAX_POINTS
    p[L.LOAD_POINTS] = n
    p[base:base + n] = position
    p[base + m:base + m + n] = scale * np.asarray(force, dtype=np.float64)
    if mass is not None:
        p[L.LOAD_MASS_ON] = 1.0
        p[base + 2 * m:base + 2 * m + n] = mass


@kernel
def table_load(x: float, p):
    """(F_load N, m kg, dm/dx kg/m) at piston position ``x`` m from the packed table."""
    n = int(p[L.LOAD_POINTS])
    base, m = L.LOAD_TABLE, L.LOAD_MAX_POINTS
    xs = p[base:base + n]
    j = 0
    if x <= xs[0]:
        j, frac, inside = 0, 0.0, False
    elif x >= xs[n - 1]:
        j, frac, inside = n - 2, 1.0, False
    else:
        while xs[j + 1] < x:
            j += 1
        frac, inside = (x - xs[j]) / (xs[j + 1] - xs[j]), True
    fs = p[base + m:base + m + n]
    force = (p[L.LOAD] + p[L.LOAD_TIME]) + fs[j] + (fs[j + 1] - fs[j]) * frac
    if p[L.LOAD_MASS_ON] == 0.0:
        return force, p[L.MASS], 0.0
    ms = p[base + 2 * m:base + 2 * m + n]
    slope = (ms[j + 1] - ms[j]) / (xs[j + 1] - xs[j]) if inside else 0.0
    return force, ms[j] + (ms[j + 1] - ms[j]) * frac, slope
