"""The fit's stages and its stopping rule (hydrobench.analysis.fit_stages), on small
analytic problems whose minimum is known."""

from __future__ import annotations

import numpy as np
import pytest

from hydrobench.analysis import fit_stages as FS

S, R = "lines.a.counterbalance.setting", "lines.a.counterbalance.pilot_ratio"


def test_a_valves_pilot_ratio_is_held_first_only_with_its_setting() -> None:
    assert FS.stages(["valve.nominal_flow", S, R]) == [[0, 1], [0, 1, 2]]
    assert FS.stages([R, "cylinder.load_force"]) == [[0, 1]]
    assert FS.stages([S, "lines.b.counterbalance.pilot_ratio"]) == [[0, 1]]
    assert FS.stages([R, S, "lines.b.counterbalance.setting",
                      "lines.b.counterbalance.pilot_ratio"]) == [[1, 2], [0, 1, 2, 3]]


def test_ftol_is_a_tenth_of_a_standard_deviation_in_cost() -> None:
    # F = (n - p) s^2 / 2 at the solution; 0.1 std off raises it by 0.01 s^2 / 2
    assert FS.ftol(1004, 4) == pytest.approx(0.01 / 1000)
    assert FS.ftol(10 ** 9, 4) == 1e-8


def test_a_staged_solve_reaches_the_minimum_of_a_curved_valley() -> None:
    """Rosenbrock's valley in (x2, x3) with a third, separate parameter: the minimum
    (2, 1, 1) from a start far off, in two stages (the ratio x3 held first)."""
    def fun(z: np.ndarray) -> np.ndarray:
        return np.array([z[0] - 2.0, 10.0 * (z[2] - z[1] ** 2), 1.0 - z[1]])

    def jac(z: np.ndarray, columns: list[int] | None) -> np.ndarray:
        j = np.array([[1.0, 0.0, 0.0], [0.0, -20.0 * z[1], 10.0], [0.0, -1.0, 0.0]])
        if columns is not None:
            j[:, [c for c in range(3) if c not in columns]] = 0.0
        return j

    calls = []
    sol = FS.solve(lambda z: (calls.append(z.copy()), fun(z))[1], jac,
                   np.array([5.0, -1.2, 1.0]), np.full(3, -10.0), np.full(3, 10.0),
                   ["valve.tau", S, R], 3, method="trf")
    np.testing.assert_allclose(sol.x, [2.0, 1.0, 1.0], atol=1e-6)
    assert sol.jac.shape == (3, 3)
    assert calls[0][2] == 1.0 and any(c[2] != 1.0 for c in calls)


def test_levenberg_marquardt_fits_an_exponential_and_holds_a_bound() -> None:
    """y = 3 exp(-0.7 t) + 0.5, exactly: the three values back from a start off by x2 /
    x0.5; with the offset bounded to 0.2 at most, it ends on that bound, flagged."""
    t = np.linspace(0.0, 5.0, 40)
    y = 3.0 * np.exp(-0.7 * t) + 0.5

    def fun(x: np.ndarray) -> np.ndarray:
        return x[0] * np.exp(-x[1] * t) + x[2] - y

    def jac(x: np.ndarray) -> np.ndarray:
        e = np.exp(-x[1] * t)
        return np.column_stack([e, -x[0] * t * e, np.ones_like(t)])

    lo, hi = np.array([0.1, 0.01, -1.0]), np.array([10.0, 5.0, 1.0])
    sol = FS.levenberg_marquardt(fun, np.array([6.0, 0.35, 1.0]), jac=jac, bounds=(lo, hi),
                                 ftol=1e-12, xtol=1e-12, max_nfev=500)
    np.testing.assert_allclose(sol.x, [3.0, 0.7, 0.5], rtol=1e-6)
    assert sol.success and not sol.active_mask.any()
    np.testing.assert_allclose(sol.jac, jac(sol.x))
    hi[2] = 0.2
    sol = FS.levenberg_marquardt(fun, np.array([6.0, 0.35, 0.1]), jac=jac, bounds=(lo, hi),
                                 ftol=1e-12, xtol=1e-12, max_nfev=500)
    assert sol.x[2] == 0.2 and sol.active_mask.tolist() == [0, 0, 1]
