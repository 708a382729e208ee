"""Parameters shared by the chapter's spool-type pressure and flow valves.

The single-stage relief valve (Eq. 2.61-2.74), the pressure reducing valve
(2.75-2.87) and the compensators of the two- and three-way flow control valves
(2.88-2.104) are the same mechanism: a spool of diameter D against a preloaded
spring kj, a sharp main edge of discharge coefficient Cd with its flow force at
the jet angle, damped by an orifice (Eq. 2.42-2.46) or a piston (2.47-2.50), with
travel 0 <= x <= x_max. Their parameter vectors share this layout, their parameter
sections the keys of :func:`spec`, and their kernels the pieces below::

    K(x) = Cd pi D x sqrt(2/rho)                 main edge (Eq. 2.30 area, Eq. 2.13)
    Fr   = 2 Cd pi D x cos(theta) dp             flow force (Eq. 2.64, 2.79, 2.90)
    x'   = Q_d(F / A_d) / A_d                    damped, massless spool (Eq. 2.73, 2.86,
                                                 2.100, 2.101; :mod:`damping`)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import damping
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param, Spec, valve_keys
from hydrobench.model.orifice import DEFAULT_SMOOTHING_PA, turbulent_flow

D = 0            # spool diameter, m
CD = 1           # discharge coefficient of the main edge, -
THETA = 2        # jet angle of the flow force, rad
SPRING = 3       # spring constant kj, N/m
PRELOAD = 4      # spring pre-compression x0, m
DAMPING = 5      # damping.ORIFICE or damping.PISTON
K_DAMP = 6       # damping orifice K_0 = Cd A_d sqrt(2/rho), m^3/(s Pa^0.5)
C_DAMP = 7       # damping piston coefficient, N s/m
X_MAX = 8        # largest opening, m
DENSITY = 9      # oil density, kg/m^3
DP0 = 10         # smoothing of the main orifice (Eq. 2.14), Pa
DP0_DAMP = 11    # smoothing of the damping orifice (Eq. 2.14), Pa
N_PARAMS = 12


def preload_from_setting(setting: float, diameter: float, spring: float) -> float:
    """x0 = p_set pi D^2 / (4 kj) in m: the spring pre-compression balancing a set
    pressure (or pressure drop) ``setting`` Pa on the spool area at x = 0 (the relief
    valve's cracking pressure, Eq. 2.72; the reducing valve's p2, Eq. 2.84; the
    compensators' pressure drop, Eq. 2.93 and 2.101)."""
    return setting * math.pi * diameter * diameter / 4.0 / spring


def pack(*, diameter: float, discharge_coefficient: float, jet_angle: float, spring: float,
         preload: float, damping_kind: int, damping_k: float = 0.0, damping_c: float = 0.0,
         max_opening: float, density: float, dp0: float = DEFAULT_SMOOTHING_PA,
         dp0_damping: float = DEFAULT_SMOOTHING_PA) -> np.ndarray:
    """Parameter vector of the valve from SI values (angle in rad)."""
    p = np.zeros(N_PARAMS)
    p[D], p[CD], p[THETA], p[SPRING], p[PRELOAD] = (diameter, discharge_coefficient,
                                                    jet_angle, spring, preload)
    p[DAMPING], p[K_DAMP], p[C_DAMP] = damping_kind, damping_k, damping_c
    p[X_MAX], p[DENSITY], p[DP0], p[DP0_DAMP] = max_opening, density, dp0, dp0_damping
    return p


def spec(diameter_key: str, setting_doc: str) -> Spec:
    """The parameter section of a spool valve whose spool diameter is ``diameter_key``."""
    return {
        diameter_key: S.LENGTH,
        "jet_angle": Param("angle", "deg"),
        **valve_keys(setting_doc),
        **damping.SPEC,
    }


DIAMETER_KEYS = ("spool_diameter", "compensator_diameter")
"""The name of the spool diameter in a relief or reducing valve's section, in a flow
control valve's."""


def vector(valve: Mapping[str, Any]) -> np.ndarray:
    """Parameter vector of a spool valve from its SI section (:func:`spec`)."""
    diameter = next(valve[key] for key in DIAMETER_KEYS if key in valve)
    rho, cd, kj = valve["density"], valve["discharge_coefficient"], valve["spring_rate"]
    damp = damping.arguments(valve, diameter, rho, cd)
    return pack(diameter=diameter, discharge_coefficient=cd, jet_angle=valve["jet_angle"],
                spring=kj, preload=preload_from_setting(valve["setting"], diameter, kj),
                damping_kind=damp["damping_kind"], damping_k=damp["damping_k"],
                damping_c=damp["damping_c"], max_opening=valve["max_opening"], density=rho,
                dp0=valve["smoothing"], dp0_damping=valve["damping_smoothing"])


def compensated_flow(valve: Mapping[str, Any], throttle: float) -> float:
    """Qn = Cd At sqrt(2 dp_set / rho) in m^3/s, the flow a compensator set to the section's
    ``setting`` Pa holds through a throttle of ``throttle`` m^2 (Eq. 2.93, 2.102)."""
    return (valve["discharge_coefficient"] * throttle
            * math.sqrt(2.0 * valve["setting"] / valve["density"]))


@kernel
def end_area(p) -> float:
    """pi D^2 / 4 in m^2, the spool end the controlled pressure acts on."""
    return math.pi * p[D] * p[D] / 4.0


@kernel
def edge_flow(x: float, dp: float, p) -> float:
    """Flow in m^3/s through the main edge at opening ``x`` m and pressure drop ``dp`` Pa
    (Eq. 2.67, 2.81, 2.93, 2.103)."""
    k = p[CD] * math.pi * p[D] * max(x, 0.0) * math.sqrt(2.0 / p[DENSITY])
    return turbulent_flow(k, dp, p[DP0])


@kernel
def flow_force(x: float, dp: float, p) -> float:
    """Fr = 2 Cd pi D x cos(theta) dp in N, closing (Eq. 2.64, 2.79, 2.90)."""
    return 2.0 * p[CD] * math.pi * p[D] * max(x, 0.0) * math.cos(p[THETA]) * dp


@kernel
def damped_velocity(force: float, x: float, p) -> float:
    """Spool velocity in m/s at which the damping balances the net ``force`` N, held at
    the stops 0 and x_max (Eq. 2.73, 2.86, 2.100, 2.101)."""
    v = damping.spool_velocity(force, int(p[DAMPING]), end_area(p), p[K_DAMP], p[C_DAMP],
                               p[DP0_DAMP])
    return damping.bounded_velocity(v, x, p[X_MAX])
