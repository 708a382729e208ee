"""4/3 directional valve with a selectable geometry for each control edge (Eq. 2.110-2.112).

The spool (position x, m, -x_max..x_max) has four control edges in a Wheatstone
bridge (chapter Fig. 75): PA and BT open for x > 0, PB and AT for x < 0 (Eq. 2.110)::

    x >= 0:  QA = Q_PA - Q_AT,  QB = Q_PB - Q_BT,  with Q_PA, Q_BT open
    x <  0:  the same with Q_PB, Q_AT open

Each edge is a turbulent orifice (Eq. 2.13) whose area is any of the chapter's
geometries of :mod:`geometry` (sharp spool Eq. 2.30, triangular grooves Eq. 2.33 as
the chapter proposes for proportional valves, rectangular grooves 2.34, circular holes
2.35, ...), taken at the edge's own opening::

    o_PA = x - lap_PA,   o_BT = x - lap_BT,   o_PB = -x - lap_PB,   o_AT = -x - lap_AT

A positive lap is an overlap x_d (the edge stays shut for |x| < x_d, Eq. 2.111), a
negative lap an underlap x_u (both edges of a port open around centre, Eq. 2.112).
An optional leakage coefficient K_leak per edge adds a constant turbulent leakage
(as ``valve.py``'s K0). The port flows combine as qA = qPA - qAT, qB = qPB - qBT,
qP = qPA + qPB, qT = qAT + qBT; an asymmetric valve simply has different edge rows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components.geometry import SHAPES, edge_area
from hydrobench.model.components.spec import EDGE_KEYS, Param
from hydrobench.model.orifice import turbulent_flow

SHAPE = 0        # geometry shape code (geometry.SHAPES)
G1 = 1           # first geometric parameter of the shape
G2 = 2           # second geometric parameter of the shape
LAP = 3          # overlap (> 0) or underlap (< 0), m
CD = 4           # discharge coefficient, -
K_LEAK = 5       # leakage K of the closed edge, m^3/(s Pa^0.5)
N_EDGE = 6

PA, PB, AT, BT = 0, 1, 2, 3
EDGE_NAMES = ("PA", "PB", "AT", "BT")

SPEC = {
    **{f"edge_{name}": Param("edge") for name in EDGE_NAMES},
    "density": S.DENSITY, "smoothing": S.SMOOTHING,
}
"""The valve section of a component file (config/components/proportional_valve.yaml)."""


def edge_row(shape: str, g1: float, g2: float = 0.0, lap: float = 0.0,
             discharge_coefficient: float = 0.61, k_leak: float = 0.0) -> list[float]:
    """One row of the edge table from a shape name and its SI parameters."""
    return [float(SHAPES[shape]), g1, g2, lap, discharge_coefficient, k_leak]


def edge_row_of(edge: Mapping[str, Any]) -> list[float]:
    """The row of an SI edge mapping {shape, its geometry (spec.EDGE_KEYS), overlap,
    discharge_coefficient, leakage}."""
    g = [edge[key] for key in EDGE_KEYS[edge["shape"]]]
    return edge_row(edge["shape"], g[0], g[1] if len(g) > 1 else 0.0, edge.get("overlap", 0.0),
                    edge.get("discharge_coefficient", 0.61), edge.get("leakage", 0.0))


def edge_table(rows: list[list[float]]) -> np.ndarray:
    """The (4, N_EDGE) edge table from rows in the order PA, PB, AT, BT."""
    table = np.asarray(rows, dtype=np.float64)
    if table.shape != (4, N_EDGE):
        raise ValueError(f"edge table must be 4 x {N_EDGE}, got {table.shape}")
    return table


@kernel
def edge_k(edges, i: int, opening: float, density: float) -> float:
    """K in m^3/(s Pa^0.5) of edge ``i`` at its opening ``opening`` m (lap applied)."""
    o = opening - edges[i, LAP]
    a = edge_area(int(edges[i, SHAPE]), o, edges[i, G1], edges[i, G2])
    return edges[i, CD] * a * math.sqrt(2.0 / density) + edges[i, K_LEAK]


@kernel
def flows(x: float, pp: float, pa: float, pb: float, pt: float, edges, density: float,
          dp0: float):
    """Port flows (qA, qB, qP, qT) in m^3/s at spool position ``x`` m (Eq. 2.110-2.112)."""
    q_pa = turbulent_flow(edge_k(edges, PA, x, density), pp - pa, dp0)
    q_pb = turbulent_flow(edge_k(edges, PB, -x, density), pp - pb, dp0)
    q_at = turbulent_flow(edge_k(edges, AT, -x, density), pa - pt, dp0)
    q_bt = turbulent_flow(edge_k(edges, BT, x, density), pb - pt, dp0)
    return q_pa - q_at, q_pb - q_bt, q_pa + q_pb, q_at + q_bt
