"""The fit's Broyden-updated Jacobians (hydrobench.analysis.fit_secant) on small analytic
problems: the update meets the secant condition, the solve ends at the minimum scipy's
trust-region solver finds with the exact Jacobian, and the Jacobian it hands back is
the exact one there, even when the updates alone would stop it short."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from hydrobench.analysis import fit_secant as SC
from hydrobench.analysis import fit_stages as FS

T = np.linspace(0.0, 5.0, 60)
NOISE = np.random.default_rng(4).normal(0.0, 0.02, T.size)
Y = 3.0 * np.exp(-0.7 * T) + 0.5 * np.cos(1.3 * T) + NOISE
"""A decaying exponential and a cosine, with noise: the minimum is not at the true
values, so the solver has to find it."""


def fun(x: np.ndarray) -> np.ndarray:
    return x[0] * np.exp(-x[1] * T) + x[2] * np.cos(x[3] * T) - Y


def jac(x: np.ndarray) -> np.ndarray:
    e = np.exp(-x[1] * T)
    return np.column_stack([e, -x[0] * T * e, np.cos(x[3] * T),
                            -x[2] * T * np.sin(x[3] * T)])


START = np.array([6.0, 0.35, 1.0, 1.1])
BOUNDS = (np.zeros(4), np.full(4, 20.0))


def reference() -> np.ndarray:
    """The minimum by scipy's TRF with the exact Jacobian at tight tolerances."""
    return least_squares(fun, START, jac=jac, bounds=BOUNDS, ftol=1e-15, xtol=1e-15,
                         gtol=1e-15, method="trf").x


def test_an_update_meets_the_secant_condition_and_every_other_is_exact() -> None:
    calls = []
    secant = SC.SecantJacobian(fun, lambda x: (calls.append(x.copy()), jac(x))[1])
    x0, x1, x2 = START, START + [0.1, -0.02, 0.05, 0.01], START + [0.15, -0.03, 0.0, 0.02]
    for x in (x0, x1, x2):
        secant.fun(x)
    j0 = secant.jac(x0)
    assert secant.exact and len(calls) == 1
    j1 = secant.jac(x1)
    assert not secant.exact and len(calls) == 1
    s = x1 - x0
    np.testing.assert_allclose(j1 @ s, fun(x1) - fun(x0), rtol=1e-12, atol=1e-12)
    # the least change: J1 - J0 is of rank one, along s
    np.testing.assert_allclose((j1 - j0) @ np.array([s[1], -s[0], 0.0, 0.0]), 0.0,
                               atol=1e-12)
    secant.jac(x2)
    assert secant.exact and len(calls) == 2 and secant.differences == 2


@pytest.mark.parametrize("solver", [least_squares, FS.levenberg_marquardt])
def test_the_solve_ends_at_the_minimum_with_the_exact_jacobian_there(solver) -> None:  # noqa: ANN001
    taken = []

    def counted(x: np.ndarray) -> np.ndarray:
        taken.append(x.copy())
        return jac(x)

    sol = SC.minimise(solver, fun, counted, START, BOUNDS, ftol=1e-12, xtol=1e-12)
    np.testing.assert_allclose(sol.x, reference(), rtol=1e-6)
    np.testing.assert_allclose(sol.jac, jac(sol.x), rtol=1e-12)
    assert sol.njev == len(taken)


def test_far_off_the_differences_follow_every_large_gain() -> None:
    """From this start the trust-region solver on every other Jacobian updated ends in
    another basin (a cosine of frequency 11.5 and no amplitude) when updates follow
    even the large gains of the first steps; with the differences after each step that
    halved the cost or more (GAIN) it ends at the minimum."""
    loose = SC.minimise(least_squares, fun, jac, START, BOUNDS, ftol=1e-12, xtol=1e-12,
                        gain=1.0)
    assert abs(loose.x[3] - reference()[3]) > 1.0
    kept = SC.minimise(least_squares, fun, jac, START, BOUNDS, ftol=1e-12, xtol=1e-12)
    np.testing.assert_allclose(kept.x, reference(), rtol=1e-6)


TE = np.linspace(0.0, 5.0, 40)
YE = 3.0 * np.exp(-0.7 * TE) + 0.5 + np.random.default_rng(1).normal(0.0, 0.01, TE.size)


def exp_fun(x: np.ndarray) -> np.ndarray:
    return x[0] * np.exp(-x[1] * TE) + x[2] - YE


def exp_jac(x: np.ndarray) -> np.ndarray:
    e = np.exp(-x[1] * TE)
    return np.column_stack([e, -x[0] * TE * e, np.ones_like(TE)])


@pytest.mark.parametrize("solver", [least_squares, FS.levenberg_marquardt])
def test_a_solve_stopped_short_by_stale_updates_is_taken_up_again(solver) -> None:  # noqa: ANN001
    """An exponential with an offset and noise (one minimum). With the differences
    taken once per (re)start only, the updates alone stop the solver short of the
    minimum; the restarts from the differences' Jacobian reach it."""
    start, bounds = np.array([6.0, 0.35, 1.0]), (np.zeros(3), np.full(3, 20.0))
    best = least_squares(exp_fun, start, jac=exp_jac, ftol=1e-15, xtol=1e-15,
                         gtol=1e-15).cost
    stale = SC.SecantJacobian(exp_fun, exp_jac, every=10 ** 6, gain=1.0)
    alone = solver(stale.fun, start, jac=stale.jac, bounds=bounds, ftol=1e-4, xtol=1e-12)
    assert alone.cost > best * (1.0 + 1e-6)
    sol = SC.minimise(solver, exp_fun, exp_jac, start, bounds, every=10 ** 6, gain=1.0,
                      ftol=1e-4, xtol=1e-12)
    assert sol.cost <= best * (1.0 + 1e-7)
    np.testing.assert_allclose(sol.jac, exp_jac(sol.x), rtol=1e-12)
