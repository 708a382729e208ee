"""A restriction described by a manufacturer's table instead of a formula.

Q(dp) table: points (dp_i, Q_i), dp_i > 0 increasing, as read from a datasheet's
pressure-drop curve. The flow is interpolated linearly in s = sqrt(|dp|) through the
origin (so a turbulent orifice, Q = K sqrt(dp), is reproduced exactly by any two of its
points), extrapolated beyond the last point as the orifice ``Q_n sqrt(dp / dp_n)``, and
odd in dp with the smoothing step of Eq. 2.14 near zero::

    Q = step(dp) g(sqrt|dp|),   g piecewise linear through (0, 0), (sqrt dp_i, Q_i)

Kv table: points (opening s_j, Kv_j) with Kv in m^3/h of water at 1 bar, the usual
valve rating. For oil of density rho (Kv's reference density 1000 kg/m^3)::

    Q = Kv / 3600 sqrt(1000 / rho) sqrt(dp / 1e5 Pa),  i.e.  K = Kv / 3600 sqrt(1000 / (rho 1e5))

and the turbulent orifice of Eq. 2.13 with that K at the interpolated opening.
"""

from __future__ import annotations

import math

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import smooth_step, turbulent_flow

SPEC = {
    "flow_table": Param("table", columns=("pressure", "flow")),
    "kv_table": Param("table", columns=("ratio", "kv")),
    "density": S.DENSITY, "smoothing": S.SMOOTHING,
}
"""The restriction section of a component file (config/components/restriction_table.yaml)."""

KV_REFERENCE_DENSITY = 1000.0
"""kg/m^3: Kv is rated with water."""
KV_REFERENCE_DROP = 1e5
"""Pa: Kv is the flow at 1 bar."""


def check_table(x: np.ndarray, y: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Validated float arrays of a table: same length >= 1, x increasing, y >= 0."""
    xa = np.ascontiguousarray(x, dtype=np.float64)
    ya = np.ascontiguousarray(y, dtype=np.float64)
    if xa.ndim != 1 or xa.shape != ya.shape or xa.size < 1:
        raise ValueError(f"{what}: need two equal-length lists of at least one point")
    if np.any(np.diff(xa) <= 0.0):
        raise ValueError(f"{what}: the first column must increase strictly")
    if np.any(ya < 0.0):
        raise ValueError(f"{what}: values must not be negative")
    return xa, ya


def kv_to_k(kv: float, density: float) -> float:
    """K in m^3/(s Pa^0.5) of a Kv value in m^3/h for oil of ``density`` kg/m^3."""
    return kv / 3600.0 * math.sqrt(KV_REFERENCE_DENSITY / (density * KV_REFERENCE_DROP))


@kernel
def table_flow(dp: float, dp_table, q_table, dp0: float) -> float:
    """Flow in m^3/s at pressure drop ``dp`` Pa from a Q(dp) table (dp > 0 increasing)."""
    s = math.sqrt(abs(dp))
    n = dp_table.shape[0]
    s_last = math.sqrt(dp_table[n - 1])
    if s >= s_last:
        g = q_table[n - 1] * s / s_last
    else:
        s_prev = 0.0
        q_prev = 0.0
        g = 0.0
        for i in range(n):
            s_i = math.sqrt(dp_table[i])
            if s <= s_i:
                g = q_prev + (q_table[i] - q_prev) * (s - s_prev) / (s_i - s_prev)
                break
            s_prev = s_i
            q_prev = q_table[i]
    return smooth_step(dp, dp0) * g


@kernel
def kv_flow(opening: float, dp: float, opening_table, kv_table, density: float,
            dp0: float) -> float:
    """Flow in m^3/s through a restriction with a Kv(opening) table, Kv in m^3/h."""
    kv = np.interp(opening, opening_table, kv_table)
    k = kv / 3600.0 * math.sqrt(KV_REFERENCE_DENSITY / (density * KV_REFERENCE_DROP))
    return turbulent_flow(k, dp, dp0)
