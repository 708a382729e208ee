"""The least-squares solve of a fit: in stages where a counterbalance valve's setting and
pilot ratio are both fitted, and stopped when the cost no longer moves by a tenth of a
standard deviation's worth.

Stages. A counterbalance valve in line ``l`` opens (chapter section 2.11, the force
balance Eq. 2.105 with the poppet closed; :mod:`hydrobench.model.components.counterbalance`)
when ``(p1 - p2) + r (p3 - p2) > s``: p1 the held chamber's pressure, p3 the pilot line's,
p2 the outlet, r = A3/A1 the pilot ratio (the chapter's Fig. 72), s the setting. While
the load goes down, the cylinder's balance ties p1 to p3 (p1 = P + a p3, P the load
pressure, a the chambers' area ratio), so the pilot pressure a lowering record shows is
about ``p3 = (s - P + D) / (r + a)``, D the spring's and the outlet's share of the
opening; the records fix that combination tightly and s and r apart only weakly
(correlation about -0.99). In (s, r) with the other parameters right that valley is
nearly the straight line s = P - D + p3 (r + a); with the load and the flows still wrong
(a start off by x2 / x0.5) it bends with them, the trust-region steps overshoot it, and
the fit crawls, or ends in another basin (a high setting, a low ratio and a large
nominal flow that lowers the load with a pilot pressure near the supply's). So when both
keys of a valve are fitted the fit runs in two stages: first every key but the pilot
ratios (held at their start: no valley, the problem is well conditioned; the load, the
flows and the setting that best fits the lowering at that ratio), then all keys from
there, which starts at the valley and moves along it. Any other set of keys is one stage.

Stopping. scipy's ``ftol`` stops where a step lowers the cost F = 1/2 sum f^2 by less
than ftol F. Near the solution F = (n - p) s^2 / 2 (s^2 the residual variance), and a
parameter k standard deviations off raises F by k^2 s^2 / 2, so ftol = k^2 / (n - p)
with k = FTOL_SIGMA (0.1) stops once the step's gain is worth less than a tenth of a
standard deviation (never tighter than scipy's default 1e-8): the last iterations of a
fit stopped at scipy's 1e-8 moved the values by thousandths of their std.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import least_squares

FTOL_SIGMA = 0.1
"""k: the fit stops when a step's gain in cost is worth less than k standard deviations
of the parameters (module docstring)."""
HELD_FIRST = "pilot_ratio"
"""The leaf of a counterbalance valve's key held in the first stage (module docstring)."""


def stages(keys: Sequence[str]) -> list[list[int]]:
    """The fit's stages, each the indices of ``keys`` it fits: every key but the pilot
    ratios of the valves whose setting is fitted too, then all; else all at once."""
    held = [keys.index(f"lines.{line}.counterbalance.{HELD_FIRST}") for line in ("a", "b")
            if f"lines.{line}.counterbalance.{HELD_FIRST}" in keys
            and f"lines.{line}.counterbalance.setting" in keys]
    every = list(range(len(keys)))
    return [[i for i in every if i not in held], every] if held else [every]


def ftol(residuals: int, parameters: int) -> float:
    """scipy's ``ftol`` for ``residuals`` residuals and ``parameters`` parameters:
    FTOL_SIGMA^2 / (n - p), at least 1e-8 (module docstring)."""
    return max(FTOL_SIGMA ** 2 / max(residuals - parameters, 1), 1e-8)


def solve(fun: Callable[[np.ndarray], np.ndarray],
          jac: Callable[[np.ndarray, Sequence[int] | None], np.ndarray],
          z0: np.ndarray, lo: np.ndarray, hi: np.ndarray, keys: Sequence[str],
          residuals: int, **options: Any) -> Any:
    """scipy's ``least_squares`` (TRF, ``options``) of ``fun`` from ``z0`` inside
    (``lo``, ``hi``), in the :func:`stages` of ``keys``; ``jac(z, columns)`` gives the
    Jacobian's ``columns`` (None: all) at the full point z, the others zero. Returns the
    last stage's result, over all parameters (its ``nfev`` and ``njev`` summed)."""
    z = np.array(z0, dtype=float)
    tol = ftol(residuals, len(keys))
    nfev = njev = 0
    sol = None
    for free in stages(keys):
        if len(free) == z.size:
            sol = least_squares(fun, z, jac=lambda w: jac(w, None), bounds=(lo, hi),
                                ftol=tol, **options)
        else:
            index = np.array(free)
            held = z.copy()

            def full(w: np.ndarray, held: np.ndarray = held,
                     index: np.ndarray = index) -> np.ndarray:
                x = held.copy()
                x[index] = w
                return x

            def part(w: np.ndarray, full: Callable[..., np.ndarray] = full) -> np.ndarray:
                return fun(full(w))

            def part_jac(w: np.ndarray, full: Callable[..., np.ndarray] = full,
                         free: list[int] = free, index: np.ndarray = index) -> np.ndarray:
                return jac(full(w), free)[:, index]

            sol = least_squares(part, z[index], jac=part_jac, bounds=(lo[index], hi[index]),
                                ftol=tol, **options)
            z = full(sol.x)
        nfev += sol.nfev
        njev += sol.njev or 0
    assert sol is not None
    sol.nfev, sol.njev = nfev, njev
    return sol
