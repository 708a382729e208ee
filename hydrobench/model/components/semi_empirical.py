"""Semi-empirical valve models and their identification (chapter section 2.16, Eq. 2.125-2.135).

Orifice with a semi-empirical flow coefficient (Eq. 2.125-2.126), e.g. the chapter's
Ct = (30 l/min) / sqrt(100 bar) = 1.58e-7 m^3/(s Pa^0.5)::

    Qt = Ct step(p1 - p2) sqrt(|p1 - p2|),   Ct = Cd A sqrt(2/rho)

Proportional directional valve (Eq. 2.127-2.129), spool as a first-order lag with
tau = 1/(2 pi f_-45) from the Bode plot, flow proportional to the spool signal U::

    U' = (U_in - U) / tau                            (2.127-2.128)
    Q  = Cv U sqrt(dp)                               (2.129)
    U > 0: QA = Cv U sgn(pP - pA) sqrt|pP - pA|,  QB = Cv U sgn(pT - pB) sqrt|pT - pB|,
           QP = QA, QT = -QB
    U < 0: QA = Cv U sgn(pA - pT) sqrt|pA - pT|,  QB = Cv U sgn(pB - pP) sqrt|pB - pP|,
           QP = QB, QT = -QA

(the chapter's example: 24 l/min at 35 bar and 10 V gives Cv = 2.138e-8
m^3/(s V Pa^0.5), 200 Hz gives tau = 7.96e-4 s). The sign functions are the smoothed
step of Eq. 2.14.

Pressure relief valve (Eq. 2.131, 2.134-2.135): the flow coefficient K of the main
orifice is the state, the spool's inertia neglected and its damping linearised (the
simplification of section 2.16.4 of Eq. 2.132)::

    Cdyna K' + (C1 + C2 p1) K = p1 - pref,    Q1 = K sqrt(p1)               (2.134)
    steady state:  Q1 = (p1 - pref) / (C1 / sqrt(p1) + C2 sqrt(p1))         (2.135)

with the boundary 0 <= K <= K_max (closed below pref; fully open). Units: K in
m^3/(s Pa^0.5), C1 in Pa^1.5 s/m^3, C2 in Pa^0.5 s/m^3, Cdyna in Pa^1.5 s^2/m^3.

Identification (section 2.16.5). Two points (p, Q) of a measured characteristic at one
setting pref make Eq. 2.135 linear in C1 and C2::

    (p_i - pref) / Q_i = C1 / sqrt(p_i) + C2 sqrt(p_i)

(more points: least squares). The chapter's example, 90 bar / 10 l/min and 105 bar /
40 l/min at pref = 80 bar, solves to C1 = 5.31e13 and C2 = -3.90e6. The chapter prints
"C1 = 5.3e13 and C2 = 3.8e6": its minus signs are lost throughout the extraction and
both printed values are the exact ones cut (not rounded) to two digits (5.309e13,
-3.899e6). C2 < 0 is physical: the measured curve is flatter than a spring alone would
give (with C2 = 0 the 105 bar point would pass only 27 l/min), so the hydraulic forces
proportional to the opening help it open (an impulse flange, cf. Eq. 2.57-2.60). Eq.
2.134 then holds while C1 + C2 p1 > 0, here p1 < 136 bar.

Cdyna is fitted to a measured step response by least squares (:func:`fit_cdyna`); as
the chapter notes, this needs the rest of the test system (flow source, volume, bulk
modulus), so the fit takes a simulator of that system as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from hydrobench.model._jit import kernel
from hydrobench.model.components import spec as S
from hydrobench.model.components.spec import Param
from hydrobench.model.errors import HydrobenchError
from hydrobench.model.orifice import smooth_step, turbulent_flow


class IdentificationError(HydrobenchError, ValueError):
    """The data cannot identify the semi-empirical parameters; ``str()`` says why."""


DIRECTIONAL_SPEC = {
    "nominal_flow": S.FLOW, "nominal_pressure_drop": S.PRESSURE,
    "nominal_voltage": Param("voltage", "V", positive=True),
    "phase_lag_frequency": Param("frequency", "Hz", positive=True),
    "density": S.DENSITY, "smoothing": S.SMOOTHING,
}
"""The Cv valve's section (config/components/semi_empirical_directional.yaml)."""

RELIEF_SPEC = {
    "reference_pressure": S.PRESSURE,
    "points": Param("table", columns=("pressure", "flow")),
    "cdyna": S.COEFFICIENT, "max_k": S.ORIFICE,
}
"""The C1-C2-Cdyna relief valve's section (config/components/semi_empirical_relief.yaml)."""


@kernel
def ct_flow(ct: float, dp: float, dp0: float) -> float:
    """Qt = Ct step(dp) sqrt(|dp|) in m^3/s (Eq. 2.125)."""
    return turbulent_flow(ct, dp, dp0)


@kernel
def spool_rate(u_in: float, u: float, tau: float) -> float:
    """U' = (U_in - U) / tau in V/s (Eq. 2.127)."""
    return (u_in - u) / tau


@kernel
def directional_flows(u: float, cv: float, pp: float, pa: float, pb: float, pt: float,
                      dp0: float):
    """(QA, QB, QP, QT) in m^3/s of the Cv valve at spool signal ``u`` V (Eq. 2.129)."""
    if u > 0.0:
        qa = cv * u * smooth_step(pp - pa, dp0) * math.sqrt(abs(pp - pa))
        qb = cv * u * smooth_step(pt - pb, dp0) * math.sqrt(abs(pt - pb))
        return qa, qb, qa, -qb
    if u < 0.0:
        qa = cv * u * smooth_step(pa - pt, dp0) * math.sqrt(abs(pa - pt))
        qb = cv * u * smooth_step(pb - pp, dp0) * math.sqrt(abs(pb - pp))
        return qa, qb, qb, -qa
    return 0.0, 0.0, 0.0, 0.0


@kernel
def relief_k_rate(k: float, p1: float, pref: float, c1: float, c2: float, cdyna: float,
                  k_max: float) -> float:
    """K' of the semi-empirical relief valve (Eq. 2.134), held at 0 <= K <= K_max."""
    rate = (p1 - pref - (c1 + c2 * p1) * k) / cdyna
    if k <= 0.0 and rate < 0.0:
        return 0.0
    if k >= k_max and rate > 0.0:
        return 0.0
    return rate


@kernel
def relief_flow(k: float, p1: float) -> float:
    """Q1 = K sqrt(p1) in m^3/s (Eq. 2.131, 2.134); no flow at p1 <= 0."""
    return max(k, 0.0) * math.sqrt(max(p1, 0.0))


def static_flow(p1: float, pref: float, c1: float, c2: float) -> float:
    """Steady relief flow Q1 in m^3/s at p1 Pa (Eq. 2.135); zero below pref."""
    if p1 <= pref:
        return 0.0
    return (p1 - pref) / (c1 / math.sqrt(p1) + c2 * math.sqrt(p1))


def identify_static(points: Sequence[tuple[float, float]],
                    pref: float) -> tuple[float, float]:
    """(C1, C2) of Eq. 2.135 from points (p1 Pa, Q1 m^3/s) at the setting ``pref`` Pa.

    Two points solve the linear system exactly, more are fitted by least squares.
    Raises IdentificationError for fewer than two distinct pressures, a point at or
    below pref, a non-positive flow, or a result without a valid range (C1 <= 0).
    """
    if len(points) < 2:
        raise IdentificationError(f"need at least two points, got {len(points)}")
    rows, rhs = [], []
    for p1, q1 in points:
        if not (math.isfinite(p1) and math.isfinite(q1)):
            raise IdentificationError("points must be finite numbers")
        if p1 <= pref:
            raise IdentificationError(
                f"point at {p1 / 1e5:g} bar is not above pref = {pref / 1e5:g} bar")
        if q1 <= 0.0:
            raise IdentificationError(f"flow at {p1 / 1e5:g} bar must be positive")
        rows.append([1.0 / math.sqrt(p1), math.sqrt(p1)])
        rhs.append((p1 - pref) / q1)
    pressures = {round(p1, 6) for p1, _ in points}
    if len(pressures) < 2:
        raise IdentificationError("the points need at least two different pressures")
    (c1, c2), *_ = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)
    if c1 <= 0.0:
        raise IdentificationError(
            f"the points give C1 = {c1:.3g} <= 0: no opening spring; check the points")
    return float(c1), float(c2)


def valid_pressure_limit(c1: float, c2: float) -> float:
    """Highest p1 in Pa for which Eq. 2.134 is stable (C1 + C2 p1 > 0); inf if C2 >= 0."""
    return math.inf if c2 >= 0.0 else -c1 / c2


def fit_cdyna(times: np.ndarray, measured: np.ndarray, simulate: Callable[[float], np.ndarray],
              guess: float) -> tuple[float, float]:
    """Cdyna by least squares on a step response; returns (Cdyna, RMS residual in Pa).

    ``simulate(cdyna)`` returns p1 at ``times`` of the test system (flow source, volume,
    the valve of Eq. 2.134 with the identified C1, C2); ``measured`` is p1 at ``times``.
    The search runs on log(Cdyna), so Cdyna stays positive, starting from ``guess``.
    """
    from scipy.optimize import least_squares

    measured = np.asarray(measured, dtype=np.float64)
    if guess <= 0.0 or not math.isfinite(guess):
        raise IdentificationError("the starting guess of Cdyna must be positive")
    if measured.shape != np.shape(times) or measured.size < 3:
        raise IdentificationError("need at least three measured samples matching the times")

    def residual(z: np.ndarray) -> np.ndarray:
        return (simulate(math.exp(z[0])) - measured) / 1e5

    result = least_squares(residual, [math.log(guess)], x_scale=[1.0], diff_step=[1e-4])
    if not result.success:
        raise IdentificationError(f"the Cdyna fit did not converge: {result.message}")
    rms = float(np.sqrt(np.mean(result.fun ** 2))) * 1e5
    return math.exp(result.x[0]), rms
