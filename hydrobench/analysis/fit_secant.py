"""A least-squares solve that forms the finite-difference Jacobian at every other
iterate only, and updates it by Broyden's rank-one formula in between.

Why. A fit's Jacobian costs 2 p model runs (p parameters: scipy's 3-point differences,
:mod:`hydrobench.analysis.fit_jacobian`) where a residual evaluation costs one, so the
Jacobians are most of a fit's time (crane4 of benchmarks/bench_fit.py: 4.5 of its 5.5 s).
Between two iterates x and x + s the residuals' change y = f(x + s) - f(x) is known,
and Broyden's update J+ = J + (y - J s) s^T / (s^T s) is the least change of J that
satisfies the secant condition J+ s = y (Dennis and Schnabel, Numerical Methods for
Unconstrained Optimization and Nonlinear Equations, 1983, section 8.1; for least
squares Madsen, Nielsen and Tingleff, Methods for Non-Linear Least Squares Problems,
2004, section 3.4). Along the fit's valleys consecutive steps keep their direction, so
the update is good for the next step; the differences are taken again at every
EVERY-th Jacobian call.

Safeguards. Far from the solution, where a step still lowers the cost by more than GAIN
of it, the Jacobian changes too fast along a step for an update: the differences are
taken again after such a step (test/test_fit_secant.py has a start from which the
updates alone lead the trust-region solver into another basin). A solver may stop on an
updated Jacobian (its step then gains little because the Jacobian is off, not because
the point is the solution): the solve is then taken up again from the point it stopped
at with the differences' Jacobian, until a restart gains less than ``ftol`` of the cost.
The Jacobian the result carries (the fit's covariance) is always the differences' own
at the final point.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

EVERY = 2
"""Every EVERY-th Jacobian a solver asks for is the finite differences' (module
docstring); the others are Broyden updates."""
GAIN = 0.5
"""A step that lowered the cost by more than this share of it is followed by the
differences' Jacobian: far from the solution (the cost still falling fast) the Jacobian
changes too fast along a step for an update, which would lead the solver elsewhere."""
RESTARTS = 5
"""Most restarts of a solve that stopped on an updated Jacobian."""
_KEPT = 16
"""Residual vectors kept for the updates (the solver's recent points)."""


class SecantJacobian:
    """The residuals ``fun`` and their Jacobian for a solver: the finite-difference
    ``jac`` at every ``every``-th call, after :meth:`reset` and after a step that lowered
    the cost by more than ``gain`` of it, Broyden's update of the last Jacobian between
    (module docstring). ``exact`` tells whether the last Jacobian given
    was the differences' own, ``differences`` counts those."""

    def __init__(self, fun: Callable[[np.ndarray], np.ndarray],
                 jac: Callable[[np.ndarray], np.ndarray], every: int = EVERY,
                 gain: float = GAIN) -> None:
        self._fun, self._jac, self.every, self.gain = fun, jac, every, gain
        self._seen: dict[bytes, np.ndarray] = {}
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # x, f, J
        self._updates = 0
        self.exact = False
        self.differences = 0

    def fun(self, x: np.ndarray) -> np.ndarray:
        """The residuals at ``x``, kept for the next update."""
        f = self._fun(x)
        self._seen[x.tobytes()] = f
        while len(self._seen) > _KEPT:
            del self._seen[next(iter(self._seen))]
        return f

    def exact_jacobian(self, x: np.ndarray) -> np.ndarray:
        """The finite-difference Jacobian at ``x`` (and the start of the next updates)."""
        j = self._jac(x)
        self.differences += 1
        self._updates = 0
        self.exact = True
        f = self._seen.get(x.tobytes())
        self._last = None if f is None else (x.copy(), f, j)
        return j

    def jac(self, x: np.ndarray) -> np.ndarray:
        """The Jacobian at ``x``: Broyden's update of the last one along the step to ``x``
        while fewer than EVERY - 1 updates followed the last differences and the
        residuals at ``x`` are known; else the differences'."""
        f = self._seen.get(x.tobytes())
        if self._last is None or f is None or self._updates >= self.every - 1:
            return self.exact_jacobian(x)
        x0, f0, j0 = self._last
        if float(f @ f) < (1.0 - self.gain) * float(f0 @ f0):
            return self.exact_jacobian(x)
        s = x - x0
        ss = float(s @ s)
        if ss == 0.0:
            return j0
        j = j0 + np.outer(f - f0 - j0 @ s, s) / ss
        self._updates += 1
        self.exact = False
        self._last = (x.copy(), f, j)
        return j

    def reset(self) -> None:
        """The next Jacobian is the differences'."""
        self._last = None


def minimise(solver: Callable[..., Any], fun: Callable[[np.ndarray], np.ndarray],
             jac: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
             bounds: tuple[np.ndarray, np.ndarray], every: int = EVERY,
             gain: float = GAIN, **options: Any) -> Any:
    """``solver(fun, x0, jac=..., bounds=bounds, **options)`` (scipy's ``least_squares``
    or :func:`~hydrobench.analysis.fit_stages.levenberg_marquardt`) on the Jacobians of
    :class:`SecantJacobian`, restarted where it stopped on an updated one (module
    docstring). Returns the solver's result at the final point with the differences'
    Jacobian there; ``nfev`` summed over the restarts, ``njev`` the finite-difference
    Jacobians taken."""
    secant = SecantJacobian(fun, jac, every, gain)
    budget = options.pop("max_nfev", None)
    ftol = options.get("ftol", 1e-8)

    def run(start: np.ndarray, used: int) -> Any:
        limit = {} if budget is None else {"max_nfev": budget - used}
        return solver(secant.fun, start, jac=secant.jac, bounds=bounds, **limit, **options)

    sol = run(np.asarray(x0, dtype=float), 0)
    nfev = sol.nfev
    for _ in range(RESTARTS):
        if secant.exact or (budget is not None and nfev >= budget):
            break
        secant.reset()
        again = run(sol.x, nfev)
        nfev += again.nfev
        gained = sol.cost - again.cost
        if again.cost <= sol.cost:
            sol = again
        if gained < ftol * max(sol.cost, np.finfo(float).tiny):
            break
    if not secant.exact:
        sol.jac = secant.exact_jacobian(sol.x)
    sol.nfev, sol.njev = nfev, secant.differences
    return sol
