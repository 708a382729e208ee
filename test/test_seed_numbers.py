"""The seed documents' worked numbers come out of the code from the datasheet inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrobench.model.orifice import laminar_flow
from hydrobench.model.params import valve_k_values
from hydrobench.model.valve import (
    flow_coefficient_ct,
    flow_coefficient_cv,
    time_constant_from_phase45,
)
from hydrobench.model.volume import first_order_time_constant, pressure_rate


def test_k_values_from_the_course_datasheet(bench: dict) -> None:
    k_full, k_zero = valve_k_values(bench["valve"])
    assert k_full == pytest.approx((40 / 60000) / math.sqrt(35e5), rel=1e-12)
    assert k_zero == pytest.approx((0.45 / 60000) / math.sqrt(50e5), rel=1e-12)


def test_semi_empirical_cv_of_the_chapter_example() -> None:
    # Eq. 2.129: 24 l/min at 35 bar and 10 V
    cv = flow_coefficient_cv(24 / 60000, 10.0, 35e5)
    assert cv == pytest.approx(2.138e-8, rel=1e-3)


def test_semi_empirical_ct_of_the_chapter_example() -> None:
    # Eq. 2.125-2.126: 30 l/min at 100 bar
    assert flow_coefficient_ct(30 / 60000, 100e5) == pytest.approx(1.58e-7, rel=2e-3)


def test_time_constant_from_the_minus_45_degree_frequency() -> None:
    # Eq. 2.128: 200 Hz
    assert time_constant_from_phase45(200.0) == pytest.approx(7.96e-4, rel=1e-3)


def test_volume_orifice_exercise_reaches_63_percent_at_tau() -> None:
    """Slides: V = 2e-3 m^3, Kf = 1.6e9 Pa, R = 1e9 Pa s/m^3, built from the components."""
    volume, kf, resistance = 2e-3, 1.6e9, 1e9
    tau = first_order_time_constant(resistance, volume, kf)
    assert tau == pytest.approx(resistance * volume / kf)
    q_in = 1e-4

    def rhs(_t: float, p: np.ndarray) -> list[float]:
        return [pressure_rate(kf, volume, q_in - laminar_flow(1.0 / resistance, p[0]), 0.0)]

    sol = solve_ivp(rhs, (0.0, 5 * tau), [0.0], rtol=1e-10, atol=1e-6, dense_output=True)
    final = resistance * q_in
    assert sol.sol(tau)[0] / final == pytest.approx(1 - math.exp(-1), rel=1e-6)
    assert sol.sol(tau)[0] / final == pytest.approx(0.632, abs=5e-4)
