"""Bladder accumulator with polytropic gas (chapter section 2.15, Eq. 2.120-2.124).

Oil enters or leaves through the accumulator's port (a turbulent orifice, Eq. 2.120);
its volume is the integral of that flow (Eq. 2.121), the gas fills the rest of the
shell (Eq. 2.122) and follows the polytropic law from its precharge state (Eq. 2.123-
2.124)::

    Q_acc = Cq Av step(p_in - p_gas) sqrt(2 |p_in - p_gas| / rho)     (2.120)
    V_oil = int Q_acc dt + V_oil0                                     (2.121)
    V_gas = V_max - V_oil                                             (2.122)
    p_gas V_gas^kappa = p_gas0 V_gas0^kappa                           (2.123)
    p_gas = p_gas0 (V_gas0 / V_gas)^kappa                             (2.124)

with kappa = 1.0 (isothermal) .. 1.4 (adiabatic nitrogen). Reading: the extraction
lost the exponent kappa of Eq. 2.123; Eq. 2.124 and the text restore it. The gas law
holds in absolute pressure: the precharge p_gas0 is given gauge (as datasheets give
it) at V_gas0 = V_max (no oil), and converted with the atmospheric pressure.

Boundary (chapter): V_gas <= V_max, i.e. V_oil >= 0. With the bladder fully expanded
the anti-extrusion poppet closes the port: no oil can leave (:func:`flow` returns no
outflow at V_oil <= 0), and a step that overshoots is projected back by the test
circuit conserving the oil. The pressure build-up of the connected line (Eq. 2.23)
completes the model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.orifice import DEFAULT_SMOOTHING_PA, turbulent_flow

K_PORT = 0       # Cq Av sqrt(2/rho) of the port, m^3/(s Pa^0.5)
V_MAX = 1        # shell (gas) volume at precharge, m^3
P_GAS0 = 2       # precharge pressure, Pa gauge
KAPPA = 3        # polytropic exponent, 1.0 .. 1.4
P_ATM = 4        # atmospheric pressure, Pa absolute
DP0 = 5          # smoothing of the port orifice (Eq. 2.14), Pa
N_PARAMS = 6

SPEC = {
    "volume": S.VOLUME, "precharge": S.GAUGE_PRESSURE,
    "kappa": Param("number", min=1.0, max=1.4),
    "port_diameter": S.LENGTH, "flow_coefficient": S.COEFFICIENT, "density": S.DENSITY,
    "atmospheric_pressure": S.PRESSURE, "smoothing": S.SMOOTHING,
}
"""The accumulator section of a component file (config/components/accumulator.yaml)."""


def port_coefficient(flow_coefficient: float, diameter: float, density: float) -> float:
    """K = Cq Av sqrt(2/rho) of a round port of ``diameter`` m (Eq. 2.120)."""
    return flow_coefficient * math.pi / 4.0 * diameter * diameter * math.sqrt(2.0 / density)


def pack(*, port_k: float, volume: float, precharge: float, kappa: float,
         atmospheric_pressure: float = 101325.0,
         dp0: float = DEFAULT_SMOOTHING_PA) -> np.ndarray:
    """Parameter vector of the accumulator from SI values (precharge gauge Pa)."""
    p = np.zeros(N_PARAMS)
    p[K_PORT], p[V_MAX], p[P_GAS0], p[KAPPA] = port_k, volume, precharge, kappa
    p[P_ATM], p[DP0] = atmospheric_pressure, dp0
    return p


def vector(values: Mapping[str, Any]) -> np.ndarray:
    """The accumulator's parameter vector from its SI section (:data:`SPEC`)."""
    k = port_coefficient(values["flow_coefficient"], values["port_diameter"],
                         values["density"])
    return pack(port_k=k, volume=values["volume"], precharge=values["precharge"],
                kappa=values["kappa"], atmospheric_pressure=values["atmospheric_pressure"],
                dp0=values["smoothing"])


@kernel
def gas_volume(v_oil: float, p) -> float:
    """V_gas = V_max - V_oil in m^3 (Eq. 2.122), at most V_max."""
    return p[V_MAX] - max(v_oil, 0.0)


@kernel
def gas_pressure(v_oil: float, p) -> float:
    """Gauge gas pressure in Pa at oil volume ``v_oil`` m^3 (Eq. 2.124, absolute inside)."""
    p0_abs = p[P_GAS0] + p[P_ATM]
    return p0_abs * (p[V_MAX] / gas_volume(v_oil, p)) ** p[KAPPA] - p[P_ATM]


@kernel
def flow(p_in: float, v_oil: float, p) -> float:
    """Oil flow into the accumulator in m^3/s from a port at gauge ``p_in`` Pa (Eq. 2.120).

    No outflow while the bladder is fully expanded (V_oil <= 0).
    """
    q = turbulent_flow(p[K_PORT], p_in - gas_pressure(v_oil, p), p[DP0])
    if v_oil <= 0.0 and q < 0.0:
        return 0.0
    return q
