"""Fixed-step L-stable integrator for the small test circuits: ROS2 with a numerical Jacobian.

ROS2 (Verwer, Spee, Blom, Hundsdorfer 1999, SIAM J. Sci. Comput. 20(4)) is a two-stage,
second-order Rosenbrock method, L-stable for gamma = 1 + 1/sqrt(2)::

    W = I - gamma h J,       J = df/dy at (t_n, y_n)
    W k1 = f(t_n, y_n)
    W k2 = f(t_n + h, y_n + h k1) - 2 k1
    y_n+1 = y_n + 3/2 h k1 + 1/2 h k2

Being linearly implicit it needs no Newton iteration, so it cannot fail to converge on
the circuits' bounded rates (a valve resting on its seat); stiff modes are damped
(R(-inf) = 0). J is taken by forward differences every step. After every step the
circuit's projection puts states that stepped past a boundary back on it (the rule of
``hydrobench.model.cylinder.project_end_stops``). The default step is the bench's
real-time step, 0.2 ms.

One compiled loop serves every circuit: the right-hand side and the projection are
passed as first-class functions of fixed signatures (:data:`RHS_SIGNATURE`,
:data:`PROJECT_SIGNATURE`), so the loop is compiled once and cached on disk (numba
caches a loop specialised per function object only within one process). With
``HYDROBENCH_NO_JIT=1`` the same loop runs as plain Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np

from hydrobench.model._jit import JIT_ENABLED, activate, compiled
from hydrobench.model.errors import HydrobenchError

REALTIME_STEP = 2e-4
"""s: the bench's real-time integration step."""
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
SQRT_EPS = math.sqrt(float(np.finfo(np.float64).eps))

OK = 0
NOT_FINITE = 1

RHS_SIGNATURE = ("void(float64, float64[::1], float64[::1], float64[::1], float64[:, ::1], "
                 "float64[::1], float64[::1])")
"""rhs(t, y, p, tt, uu, dy, out): states, parameters, input table, derivatives, outputs."""
PROJECT_SIGNATURE = "void(float64[::1], float64[::1])"
"""project(y, p): put y back inside the boundaries, in place."""


class StepperError(HydrobenchError):
    """The fixed-step integration produced a non-finite state."""


def _compiled(func: Callable) -> Callable:
    """Compile the loop once for the function-typed signature (or leave it as Python)."""
    if not JIT_ENABLED:
        return func
    activate()  # numba's cache directory and the kernels' dispatchers
    import numba
    from numba import types

    vec = types.Array(types.float64, 1, "C")
    mat = types.Array(types.float64, 2, "C")
    rhs = types.FunctionType(types.void(types.float64, vec, vec, vec, mat, vec, vec))
    project = types.FunctionType(types.void(vec, vec))
    signature = types.Tuple((vec, mat, types.int64))(
        rhs, project, vec, vec, vec, mat, types.float64, types.float64, types.float64, vec,
        types.int64, types.int64)
    return numba.njit(signature, cache=True)(func)


def ros2_run(rhs, project, y0, p, tt, uu, t0, t_end, h, scales, every, n_out):  # noqa: ANN001, ANN201
    """Integrate from t0 to t_end in ROS2 steps of h; keep every ``every``-th state.

    Returns (times, states, status); the last step is shortened to land on t_end and
    the start and end are always kept. A non-finite state stops the run with status
    NOT_FINITE, the arrays ending at the last finite state.
    """
    n = y0.size
    n_steps = max(1, int(math.ceil((t_end - t0) / h - 1e-9)))
    n_keep = n_steps // every + 2
    times = np.empty(n_keep)
    states = np.empty((n_keep, n))
    y = y0.copy()
    project(y, p)
    f0 = np.empty(n)
    f1 = np.empty(n)
    out = np.empty(max(n_out, 1))
    work = np.empty(n)
    w = np.empty((n, n))
    times[0] = t0
    states[0] = y
    kept = 1
    t = t0
    for i in range(n_steps):
        hh = min(h, t_end - t)
        rhs(t, y, p, tt, uu, f0, out)
        for j in range(n):
            work[:] = y
            delta = SQRT_EPS * max(abs(y[j]), scales[j])
            work[j] = y[j] + delta
            rhs(t, work, p, tt, uu, f1, out)
            for r in range(n):
                w[r, j] = -GAMMA * hh * (f1[r] - f0[r]) / delta
        for r in range(n):
            w[r, r] += 1.0
        if not (np.all(np.isfinite(f0)) and np.all(np.isfinite(w))):
            return times[:kept], states[:kept], NOT_FINITE
        k1 = np.linalg.solve(w, f0)
        work[:] = y + hh * k1
        rhs(t + hh, work, p, tt, uu, f1, out)
        if not np.all(np.isfinite(f1)):
            return times[:kept], states[:kept], NOT_FINITE
        k2 = np.linalg.solve(w, f1 - 2.0 * k1)
        y_new = y + 1.5 * hh * k1 + 0.5 * hh * k2
        project(y_new, p)
        if not np.all(np.isfinite(y_new)):
            return times[:kept], states[:kept], NOT_FINITE
        y = y_new
        t = t0 + (i + 1) * h if i + 1 < n_steps else t_end
        if (i + 1) % every == 0 or i + 1 == n_steps:
            times[kept] = t
            states[kept] = y
            kept += 1
    return times[:kept], states[:kept], OK


@cache
def _loop() -> Callable:
    """:func:`ros2_run` compiled (loaded from the disk cache) on first use, not on import."""
    return _compiled(ros2_run)


def integrate(rhs: Callable, project: Callable, y0: np.ndarray, p: np.ndarray, tt: np.ndarray,
              uu: np.ndarray, t_end: float, *, scales: np.ndarray, step: float = REALTIME_STEP,
              t0: float = 0.0, every: int = 1, n_out: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """ROS2 at the fixed ``step`` s from t0 to t_end; returns (times, states).

    ``rhs`` and ``project`` are kernels of the signatures RHS_SIGNATURE and
    PROJECT_SIGNATURE; raises StepperError if a state becomes non-finite.
    """
    if step <= 0.0 or every < 1:
        raise ValueError("step must be positive and every at least 1")

    def vector(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float64)

    times, states, status = _loop()(compiled(rhs), compiled(project), vector(y0), vector(p),
                                    vector(tt), vector(np.atleast_2d(uu)),
                                    float(t0), float(t_end), float(step), vector(scales),
                                    int(every), int(n_out))
    if status != OK:
        raise StepperError(f"fixed-step integration: non-finite state after t = "
                           f"{times[-1]:.6g} s")
    return times, states
