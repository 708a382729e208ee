"""The least-squares solve of a fit: in stages where a counterbalance valve's setting and
pilot ratio are both fitted, and stopped when the cost no longer moves by a tenth of a
standard deviation's worth.

Stages. A counterbalance valve in line ``l`` opens (chapter section 2.11, the force
balance Eq. 2.105 with the poppet closed; :mod:`hydrobench.model.components.counterbalance`)
when ``(p1 - p2) + r (p3 - p2) > s``: p1 the held chamber's pressure, p3 the pilot line's,
p2 the outlet, r = A3/A1 the pilot ratio (the chapter's Fig. 72), s the setting. While
the load goes down at a steady speed, the piston's equation of motion (the
electrohydraulic paper's Eq. 7-8, m x'' = F_hyd, here with unequal areas: p1 A1c - p3 A3c
= F, friction aside) ties p1 to p3 (p1 = P + a p3, P = F / A1c the load pressure, a =
A3c / A1c the chambers' area ratio), so the pilot pressure a lowering record shows is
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

Solvers. Both stages of a staged fit (under the linear loss) are
:func:`levenberg_marquardt` (Levenberg-Marquardt in the box, Nielsen's damping update, an
extrapolating line search): each accepted step is tried further at 2, 4, 8 times its
length for one model run each while the cost falls (a Jacobian costs 2 p runs). The last
stage starts at the valley, along which the Gauss-Newton steps are short but keep their
direction; the first one approaches the setting's lower bound (at the start's pilot
ratio the valley lies below it), where scipy's trust-region reflective solver shortens
every step by the distance to the bound and crawled (crane4 of benchmarks/bench_fit.py:
37 Jacobians in the first stage, 13 this way). A fit in one stage, or under a robust
loss, is scipy's trust-region reflective ``least_squares``.

Stopping. scipy's ``ftol`` stops where a step lowers the cost F = 1/2 sum f^2 by less
than ftol F. Near the solution F = (n - p) s^2 / 2 (s^2 the residual variance), and a
parameter k standard deviations off raises F by k^2 s^2 / 2, so ftol = k^2 / (n - p)
with k = FTOL_SIGMA (0.1) stops once the step's gain is worth less than a tenth of a
standard deviation (never tighter than scipy's default 1e-8): the iterations scipy's
1e-8 added moved the values by about 0.1 std (crane4 of benchmarks/bench_fit.py). A first
stage, a start for the second only, stops at STAGE_FTOL.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import least_squares

FTOL_SIGMA = 0.1
"""k: the fit stops when a step's gain in cost is worth less than k standard deviations
of the parameters (module docstring)."""
STAGE_FTOL = 1e-3
"""``ftol`` of a first stage: it stops once a step gains less than 0.1 % of the cost."""
EXTRAPOLATION = 8.0
"""Longest multiple of a Levenberg-Marquardt step its line search tries."""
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


def _box_step(a: np.ndarray, g: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              free: np.ndarray) -> np.ndarray:
    """The step p minimising g p + p a p / 2 with x + p inside (lo, hi): the free
    parameters' Newton step, each that would leave the box held on its bound and the
    others solved again (at most once per parameter)."""
    p = np.zeros_like(x)
    free = free.copy()
    for _ in range(x.size):
        if not free.any():
            return p
        fixed = ~free
        rhs = -(g[free] + a[np.ix_(free, fixed)] @ p[fixed])
        p[free] = np.linalg.solve(a[np.ix_(free, free)], rhs)
        out = free & ((x + p < lo) | (x + p > hi))
        if not out.any():
            return p
        p[out] = np.clip(x[out] + p[out], lo[out], hi[out]) - x[out]
        free &= ~out
    return p


def levenberg_marquardt(fun: Callable[[np.ndarray], np.ndarray], x0: np.ndarray,
                        jac: Callable[[np.ndarray], np.ndarray],
                        bounds: tuple[np.ndarray, np.ndarray], ftol: float = 1e-8,
                        xtol: float = 1e-8, max_nfev: int = 200, **_: Any) -> Any:
    """Levenberg-Marquardt of ``fun`` from ``x0`` inside ``bounds`` (module docstring):
    the step (J^T J + lam D^2) p = -J^T f with D the largest column norms of J so far
    (scipy's ``x_scale='jac'``), parameters that would leave the box held on their bound
    (:func:`_box_step`); an accepted step is tried at 2, 4 .. EXTRAPOLATION times while
    the cost falls and the point stays inside; lam from 1e-3 max(diag(J^T J) / D^2),
    times max(1/3, 1 - (2 rho - 1)^3) after a success (rho: gain over the predicted
    one), times 2, 4, 8 .. after failures (Nielsen 1999). Stops as scipy's ``ftol``
    (a step's gain, or a failed step's predicted one with its rise, below ftol F) or
    ``xtol``. Returns a scipy ``OptimizeResult`` (x, fun, jac at x, active_mask ...)."""
    from scipy.optimize import OptimizeResult

    lo, hi = bounds
    x = np.array(x0, dtype=float)
    f = fun(x)
    cost = 0.5 * float(f @ f)
    nfev, njev = 1, 0
    jx = jac(x)
    njev += 1
    d = np.linalg.norm(jx, axis=0)
    d[d == 0.0] = 1.0
    lam, nu = None, 2.0
    status, message = 0, "the maximum number of function evaluations is exceeded"
    while nfev < max_nfev:
        d = np.maximum(d, np.linalg.norm(jx, axis=0))
        g = jx.T @ f
        a = jx.T @ jx
        at_lo = (x <= lo) & (g > 0.0)
        at_hi = (x >= hi) & (g < 0.0)
        free = ~(at_lo | at_hi)
        if lam is None:
            scaled = np.diag(a)[free] / d[free] ** 2
            lam = 1e-3 * float(np.max(scaled)) if free.any() else 1.0
        p = _box_step(a + lam * np.diag(d ** 2), g, x, lo, hi, free)
        xt = np.clip(x + p, lo, hi)
        step = xt - x
        pred = -(float(g @ step) + 0.5 * float(step @ a @ step))
        ft = fun(xt)
        nfev += 1
        ct = 0.5 * float(ft @ ft)
        if ct < cost:
            rho = (cost - ct) / pred if pred > 0.0 else 0.5
            t = 2.0
            while nfev < max_nfev and t <= EXTRAPOLATION:
                xe = x + t * p
                if np.any(xe < lo) or np.any(xe > hi):
                    break
                fe = fun(xe)
                nfev += 1
                ce = 0.5 * float(fe @ fe)
                if not ce < ct:
                    break
                xt, ft, ct = xe, fe, ce
                t *= 2.0
            dx = xt - x
            gain = cost - ct
            x, f, cost = xt, ft, ct
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * min(rho, 1.0) - 1.0) ** 3)
            nu = 2.0
            jx = jac(x)
            njev += 1
            if gain < ftol * (cost + gain):
                status, message = 2, "`ftol` termination condition is satisfied."
                break
            if np.linalg.norm(dx) < xtol * (xtol + np.linalg.norm(x)):
                status, message = 3, "`xtol` termination condition is satisfied."
                break
        else:
            lam *= nu
            nu *= 2.0
            if 0.0 < pred < ftol * cost and ct - cost < ftol * cost:
                status, message = 2, "`ftol` termination condition is satisfied."
                break
            if np.linalg.norm(step) < xtol * (xtol + np.linalg.norm(x)):
                status, message = 3, "`xtol` termination condition is satisfied."
                break
    active = np.where(x <= lo, -1, np.where(x >= hi, 1, 0))
    return OptimizeResult(x=x, fun=f, jac=jx, cost=cost, nfev=nfev, njev=njev,
                          status=status, message=message, success=status > 0,
                          active_mask=active)


def solve(fun: Callable[[np.ndarray], np.ndarray],
          jac: Callable[[np.ndarray, Sequence[int] | None], np.ndarray],
          z0: np.ndarray, lo: np.ndarray, hi: np.ndarray, keys: Sequence[str],
          residuals: int, **options: Any) -> Any:
    """The least squares of ``fun`` from ``z0`` inside (``lo``, ``hi``) in the
    :func:`stages` of ``keys`` (module docstring: scipy's TRF with ``options``, the last
    of several stages by :func:`levenberg_marquardt` under the linear loss);
    ``jac(z, columns)`` gives the Jacobian's ``columns`` (None: all) at the full point z,
    the others zero; ``residuals`` is their number. Returns the last stage's result, over
    all parameters (``nfev`` and ``njev`` summed over the stages)."""
    z = np.array(z0, dtype=float)
    tol = ftol(residuals, len(keys))
    plan = stages(keys)
    nfev = njev = 0
    sol = None
    for k, free in enumerate(plan):
        last = k == len(plan) - 1
        staged = len(plan) > 1 and options.get("loss", "linear") == "linear"
        solver: Callable[..., Any] = levenberg_marquardt if staged else least_squares
        options["ftol"] = tol if last else STAGE_FTOL
        if len(free) == z.size:
            sol = solver(fun, z, jac=lambda w: jac(w, None), bounds=(lo, hi), **options)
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

            sol = solver(part, z[index], jac=part_jac, bounds=(lo[index], hi[index]),
                         **options)
            z = full(sol.x)
        nfev += sol.nfev
        njev += sol.njev or 0
    assert sol is not None
    sol.nfev, sol.njev = nfev, njev
    return sol
