"""Linearly implicit (Rosenbrock) integration of the bench, compiled.

The bench is stiff: small oil volumes behind wide-open edges, the smoothed sign
of the friction force near v = 0, end stops. An explicit method would need
microsecond steps. RODAS3 (Sandu, Verwer, Blom, Spee, Carmichael, Potra 1997;
Hairer & Wanner, *Solving ODEs II*, section IV.7) is an L-stable, stiffly
accurate Rosenbrock method of order 3 with an embedded order-2 solution. In the
transformed form, with ``W = I/(g h) - J``::

    W u1 = f(y)
    W u2 = f(y) + 4/h u1
    W u3 = f(y + 2 u1) + (u1 - u2)/h
    W u4 = f(y + 2 u1 + u3) + (u1 - u2 - 8/3 u3)/h
    y_n+1 = y_n + 2 u1 + u3 + u4,      error estimate u4,      g = 1/2

Per step: one Jacobian, one LU and two new right-hand sides (stage 2 reuses
f(y)). The fixed-step mode takes equal steps over each call (a plant tick); the
adaptive mode controls the local error by the embedded solution.

The Jacobian is taken by forward differences over the N_DYN states that feed back; the
running integrals (flows, work) get their rows too, so that linear invariants such as
the fluid balance are kept to rounding error. The valve-driven cylinder bench (the
shipped default: ideal supply, Stribeck friction, first-order spool; with counterbalance
valves in its lines, their pilots direct or damped, and a load table) takes it in closed
form instead (:mod:`hydrobench.model.bench_jacobian`; differences still where the
equations switch branch): one right-hand side and the derivatives instead of six
right-hand sides a step (eight of eleven on a crane with a damped counterbalance pilot).
That is the exact Jacobian where the differences had an error of about 1e-7 relative, so
results move by rounding-sized amounts: against the difference Jacobian (session 5),
open_loop_step moves by at most 5e-8 of full range fixed-step (velocity; pressures 4e-9
of 100 bar, position 1e-11 of the stroke) and 6e-7 adaptive, position_servo by at most
1e-8 either way; the errors against the Radau reference of test_accuracy are unchanged
in their first three digits.

A fixed-step schedule (:func:`integrate_schedule`) allocates its scratch arrays once
(:func:`_workspace`) for all its ticks; the iteration matrix is factorised as a compact
m x m array of the m active states.
"""

from __future__ import annotations

import math

import numpy as np

from hydrobench.model import layout as L
from hydrobench.model._jit import kernel
from hydrobench.model.bench import bench_rhs, project
from hydrobench.model.bench_jacobian import core_jacobian

GAMMA = 0.5

OK = 0
NOT_FINITE = 1
RUNAWAY = 2
STEP_UNDERFLOW = 3

PRESSURE_RUNAWAY_PA = 1.0e10
VELOCITY_RUNAWAY = 1.0e3


@kernel
def difference_scales():
    """Typical magnitudes of the dynamic states, used for difference steps and tolerances."""
    s = np.empty(L.N_DYN)
    s[L.X] = 1e-2
    s[L.V] = 1e-2
    s[L.PA] = 1e5
    s[L.PB] = 1e5
    s[L.U] = 1e-1
    s[L.DU] = 1e1
    s[L.Z] = 1e-6
    s[L.PS] = 1e5
    s[L.QPC] = 1e-5
    s[L.X_PRV] = 1e-4
    s[L.V_ACC] = 1e-4
    s[L.PNA] = 1e5
    s[L.XCA] = 1e-4
    s[L.PNB] = 1e5
    s[L.XCB] = 1e-4
    s[L.XVA] = 1e-4
    s[L.XVB] = 1e-4
    s[L.PPA] = 1e5
    s[L.PPB] = 1e5
    s[L.RAMP] = 1e-1
    s[L.PLAY] = 1e-1
    return s


@kernel
def _is_active(j: int, p) -> bool:
    """False for states that the configured bench never changes (their column is zero)."""
    imposed = p[L.SPOOL_IMPOSED] != 0.0
    if j == L.U:
        return not imposed
    if j == L.DU:
        return p[L.SPOOL_ORDER] == 2.0 and not imposed
    if j == L.RAMP:
        return p[L.RAMP_RATE] > 0.0 and not imposed
    if j == L.PLAY:
        return p[L.HYSTERESIS] > 0.0 and not imposed
    if j == L.Z:
        return p[L.ACTUATOR] == 0.0 and p[L.FRICTION_MODEL] == 1.0
    if j == L.PS:
        return p[L.SUPPLY_MODE] != 0.0
    if j == L.QPC:
        return p[L.SUPPLY_MODE] == 2.0
    if j in (L.V, L.PA, L.PB):
        return p[L.DRIVE] == 0.0
    if j == L.X_PRV:
        return p[L.SUPPLY_MODE] != 0.0 and p[L.PRV_MODEL] != 0.0
    if j == L.V_ACC:
        return p[L.SUPPLY_MODE] != 0.0 and p[L.ACC_ON] != 0.0
    if j in (L.PNA, L.XCA):
        return p[L.DRIVE] == 0.0 and p[L.LINE_A + L.LINE_KIND] != 0.0
    if j in (L.PNB, L.XCB):
        return p[L.DRIVE] == 0.0 and p[L.LINE_B + L.LINE_KIND] != 0.0
    if j in (L.XVA, L.XVB):
        return p[L.VALVE_COMP_ON] != 0.0
    if j == L.PPA:
        return p[L.DRIVE] == 0.0 and p[L.PILOT_K_A] != 0.0
    if j == L.PPB:
        return p[L.DRIVE] == 0.0 and p[L.PILOT_K_B] != 0.0
    return True


@kernel
def active_states(p):
    """Indices of the dynamic states the configured bench changes (``_is_active``)."""
    idx = np.empty(L.N_DYN, dtype=np.int64)
    m = 0
    for j in range(L.N_DYN):
        if _is_active(j, p):
            idx[m] = j
            m += 1
    return idx[:m]


@kernel
def jacobian(y, u_in: float, p, edges, f0, jac, scales, active, f1, out) -> None:
    """Forward-difference Jacobian df/dy over the active dynamic columns (``active``, of
    :func:`active_states`); f0 = f(y) on return. Inactive columns are not touched: they
    are zero and no stage reads them. ``f1`` (N_STATE) and ``out`` (N_OUT) are scratch.

    The valve-driven cylinder bench takes its Jacobian in closed form instead
    (:func:`hydrobench.model.bench_jacobian.core_jacobian`) wherever that applies."""
    bench_rhs(y, u_in, p, edges, f0, out)
    if core_jacobian(y, u_in, p, edges, jac):
        return
    for j in active:
        keep = y[j]
        delta = 1e-7 * max(abs(keep), scales[j])
        y[j] = keep + delta
        bench_rhs(y, u_in, p, edges, f1, out)
        y[j] = keep
        inv = 1.0 / delta
        for i in range(L.N_STATE):
            jac[i, j] = (f1[i] - f0[i]) * inv


@kernel
def lu_factor(a, piv) -> bool:
    """In-place LU with partial pivoting of a small dense matrix; False if singular."""
    n = a.shape[0]
    for k in range(n):
        m = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                m = i
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[m, j]
                a[m, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            lik = a[i, k]
            if lik != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]
    return True


@kernel
def _factor_w(jac, gh: float, w, piv, active) -> bool:
    """Factorise M = I - g h J over the active dynamic states (W = M / (g h)) into ``w``
    (m x m, m = active.size).

    An inactive state's row and column of M are those of the identity (its rate and
    its Jacobian column are zero), so leaving them out changes no other entry of the
    factors; it only saves the work of a larger matrix.
    """
    m = active.size
    for a in range(m):
        for b in range(m):
            w[a, b] = -gh * jac[active[a], active[b]]
        w[a, a] += 1.0
    return lu_factor(w, piv)


@kernel
def _health(y) -> int:
    """OK, NOT_FINITE or RUNAWAY for a state after a step."""
    for i in range(L.N_STATE):
        if not math.isfinite(y[i]):
            return NOT_FINITE
    if (abs(y[L.PA]) > PRESSURE_RUNAWAY_PA or abs(y[L.PB]) > PRESSURE_RUNAWAY_PA
            or abs(y[L.PS]) > PRESSURE_RUNAWAY_PA or abs(y[L.V]) > VELOCITY_RUNAWAY
            or abs(y[L.PNA]) > PRESSURE_RUNAWAY_PA or abs(y[L.PNB]) > PRESSURE_RUNAWAY_PA):
        return RUNAWAY
    return OK


@kernel
def rodas3_step(y, h: float, u_in: float, p, edges, scales, work, jac, w, piv, out,
                y_new, active) -> bool:
    """One RODAS3 step of length h from y into y_new; work[3] = error estimate u4.

    ``work`` (9, N_STATE), ``jac`` (N_STATE, N_DYN), ``w`` (m, m), ``piv`` (m) and
    ``out`` are scratch arrays (:func:`_workspace`); ``active`` the m indices of
    :func:`active_states`. ``out`` does not hold y_new's outputs on return.
    Returns False when the iteration matrix is singular.

    Stage s solves W u_s = rhs_s into work[s] (u1..u4 of the module docstring) with the
    LU factors of M = I - g h J (:func:`_factor_w`): u = g h M^-1 rhs over the active
    states (an inactive state's row of M is the identity row: its u is g h rhs), the
    integrals' rows by their Jacobian rows. The four solves are written out in this
    one loop rather than called per stage, which took some 15 % longer a tick.
    """
    f0 = work[4]
    f = work[5]
    ys = work[6]
    z = work[7]
    jacobian(y, u_in, p, edges, f0, jac, scales, active, work[8], out)
    gh = GAMMA * h
    if not _factor_w(jac, gh, w, piv, active):
        return False
    inv_h = 1.0 / h
    m = active.size
    for s in range(4):
        if s == 0:
            for i in range(L.N_STATE):
                f[i] = f0[i]
        elif s == 1:
            for i in range(L.N_STATE):
                f[i] = f0[i] + 4.0 * inv_h * work[0, i]
        elif s == 2:
            for i in range(L.N_STATE):
                ys[i] = y[i] + 2.0 * work[0, i]
            bench_rhs(ys, u_in, p, edges, f, out)
            for i in range(L.N_STATE):
                f[i] += inv_h * (work[0, i] - work[1, i])
        else:
            for i in range(L.N_STATE):
                ys[i] = y[i] + 2.0 * work[0, i] + work[2, i]
            bench_rhs(ys, u_in, p, edges, f, out)
            for i in range(L.N_STATE):
                f[i] += inv_h * (work[0, i] - work[1, i] - 8.0 / 3.0 * work[2, i])
        for i in range(L.N_DYN):
            work[s, i] = gh * f[i]
        for a in range(m):
            z[a] = work[s, active[a]]
        # z = M^-1 z: the row swaps of lu_factor, then L (unit) and U substitution
        for k in range(m):
            q = piv[k]
            if q != k:
                tmp = z[k]
                z[k] = z[q]
                z[q] = tmp
        for i in range(m):
            acc = z[i]
            for j in range(i):
                acc -= w[i, j] * z[j]
            z[i] = acc
        for i in range(m - 1, -1, -1):
            acc = z[i]
            for j in range(i + 1, m):
                acc -= w[i, j] * z[j]
            z[i] = acc / w[i, i]
        for a in range(m):
            work[s, active[a]] = z[a]
        for i in range(L.N_DYN, L.N_STATE):
            acc = f[i]
            for a in range(m):
                acc += jac[i, active[a]] * work[s, active[a]]
            work[s, i] = gh * acc
    for i in range(L.N_STATE):
        y_new[i] = ys[i] + work[3, i]
    return True


@kernel
def advance_fixed(y, t: float, t_end: float, h_max: float, u_in: float, p, edges, out):
    """Integrate from t to t_end in equal RODAS3 steps no longer than h_max.

    ``y`` is updated in place, ``out`` holds the outputs at t_end. Returns
    (status, time reached, steps taken).
    """
    scales, work, active, jac, w, piv = _workspace(p)
    return _fixed_interval(y, t, t_end, h_max, u_in, p, edges, out, scales, work, active,
                           jac, w, piv)


@kernel
def _fixed_interval(y, t: float, t_end: float, h_max: float, u_in: float, p, edges, out,
                    scales, work, active, jac, w, piv):
    """:func:`advance_fixed` in the scratch arrays of :func:`_workspace` (rows 9 and 10
    of ``work`` too), which a schedule allocates once for all its intervals."""
    f = work[10]
    span = t_end - t
    if span <= 0.0:
        bench_rhs(y, u_in, p, edges, f, out)
        return OK, t, 0
    n = max(1, int(math.ceil(span / h_max - 1e-9)))
    h = span / n
    y_new = work[9]
    for step in range(n):
        if not rodas3_step(y, h, u_in, p, edges, scales, work, jac, w, piv, out, y_new,
                           active):
            return NOT_FINITE, t + step * h, step
        for i in range(L.N_STATE):
            y[i] = y_new[i]
        project(y, p)
        status = _health(y)
        if status != OK:
            return status, t + (step + 1) * h, step + 1
    bench_rhs(y, u_in, p, edges, f, out)
    return OK, t_end, n


@kernel
def _workspace(p):
    """(difference scales, stage work rows, active states, Jacobian, iteration matrix,
    pivots) of the RODAS3 steps of the bench ``p``: the matrix and the pivots sized to
    the m active states, so that the factorisation works on a compact array."""
    active = active_states(p)
    m = active.size
    return (difference_scales(), np.empty((11, L.N_STATE)), active,
            np.empty((L.N_STATE, L.N_DYN)), np.empty((m, m)), np.empty(m, dtype=np.int64))


@kernel
def _grown_step(h: float, err: float, h_max: float) -> float:
    """The step after an accepted one of error ``err`` (RMS, in tolerances): RODAS3's
    order-3 controller 0.9 err^(-1/3), growth at most 5x, never beyond ``h_max`` s."""
    factor = 5.0 if err < 1e-12 else min(5.0, max(0.2, 0.9 * err ** (-1.0 / 3.0)))
    return min(h * factor, h_max)


@kernel
def _shrunk_step(h: float, ok: bool, err: float) -> float:
    """The retry after a rejected step: the same controller, at most 5x shorter; a step
    that failed outright (``ok`` false, or a non-finite error) is cut 5x."""
    if ok and math.isfinite(err):
        return h * max(0.2, 0.9 * err ** (-1.0 / 3.0))
    return h * 0.2


@kernel
def _hermite(y0, f0, y1, f1, h: float, theta: float, y) -> None:
    """Cubic Hermite interpolation between two accepted steps (third order, as RODAS3)."""
    t2 = theta * theta
    t3 = t2 * theta
    h00 = 2.0 * t3 - 3.0 * t2 + 1.0
    h10 = t3 - 2.0 * t2 + theta
    h01 = -2.0 * t3 + 3.0 * t2
    h11 = t3 - t2
    for i in range(L.N_STATE):
        y[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


@kernel
def _dense_segment(y, t: float, t_end: float, u_in: float, h_try: float, h_max: float,
                   rtol: float, p, edges, out_times, first: int, last: int, states_out,
                   outputs_out, row: int):
    """Adaptive RODAS3 from t to t_end at command u_in, writing the interpolated state
    and outputs at ``out_times[first:last]`` (all inside (t, t_end]) from ``row`` on.
    Returns (status, time reached, next step, accepted, rejected, next row)."""
    scales, work, active, jac, w, piv = _workspace(p)
    out = np.empty(L.N_OUT)
    y_new = np.empty(L.N_STATE)
    y_old = np.empty(L.N_STATE)
    f_old = np.empty(L.N_STATE)
    f_new = np.empty(L.N_STATE)
    y_int = np.empty(L.N_STATE)
    f_int = np.empty(L.N_STATE)
    h = min(h_try, h_max)
    accepted = 0
    rejected = 0
    k = first
    while t < t_end:
        last_step = False
        h_full = h
        if t + h >= t_end - 1e-15 * max(1.0, abs(t_end)):
            h = t_end - t
            last_step = True
        ok = rodas3_step(y, h, u_in, p, edges, scales, work, jac, w, piv, out, y_new,
                         active)
        err = 0.0
        if ok:
            for i in range(L.N_DYN):
                sc = rtol * (max(abs(y[i]), abs(y_new[i])) + scales[i])
                e = work[3, i] / sc
                err += e * e
            err = math.sqrt(err / L.N_ERR_NORM)
        if ok and err <= 1.0 and math.isfinite(err):
            for i in range(L.N_STATE):
                y_old[i] = y[i]
                f_old[i] = work[4, i]
                y[i] = y_new[i]
            project(y, p)
            status = _health(y)
            if status != OK:
                return status, t + h, h, accepted, rejected, row
            bench_rhs(y, u_in, p, edges, f_new, out)
            t_new = t_end if last_step else t + h
            while k < last and out_times[k] <= t_new + 1e-12:
                theta = (out_times[k] - t) / (t_new - t)
                if theta >= 1.0:
                    for i in range(L.N_STATE):
                        y_int[i] = y[i]
                else:
                    _hermite(y_old, f_old, y, f_new, t_new - t, theta, y_int)
                bench_rhs(y_int, u_in, p, edges, f_int, out)
                row = _record(y_int, out, states_out, outputs_out, row)
                k += 1
            t = t_new
            accepted += 1
            h = _grown_step(h_full if last_step else h, err, h_max)
        else:
            rejected += 1
            h = _shrunk_step(h, ok, err)
            if h < 1e-14 * max(1.0, abs(t)):
                return STEP_UNDERFLOW, t, h, accepted, rejected, row
    return OK, t, h, accepted, rejected, row


@kernel
def advance_adaptive(y, t: float, t_end: float, h_try: float, h_max: float, u_in: float, p,
                     edges, rtol: float, out):
    """Integrate from t to t_end with error-controlled RODAS3 steps (offline mode).

    ``out`` holds the outputs at t_end. Returns (status, time reached, step to try
    next, accepted steps, rejected steps).
    """
    none = np.empty(0)
    rows = np.empty((0, L.N_STATE))
    outs = np.empty((0, L.N_OUT))
    status, reached, h_next, accepted, rejected, _ = _dense_segment(
        y, t, t_end, u_in, h_try, h_max, rtol, p, edges, none, 0, 0, rows, outs, 0)
    f = np.empty(L.N_STATE)
    bench_rhs(y, u_in, p, edges, f, out)
    return status, reached, h_next, accepted, rejected


@kernel
def _record(y, out, states_out, outputs_out, row: int) -> int:
    """Copy a state and its outputs into row ``row``; the next row's index."""
    for j in range(L.N_STATE):
        states_out[row, j] = y[j]
    for j in range(L.N_OUT):
        outputs_out[row, j] = out[j]
    return row + 1


@kernel
def integrate_schedule(y, times, commands, loads, record, h_max: float, adaptive: bool,
                       rtol: float, p, edges, states_out, outputs_out, h_first: float):
    """Integrate over consecutive intervals [times[i], times[i+1]] holding commands[i] and,
    where ``loads`` is not empty, the load stimulus loads[i] (p[LOAD_TIME], N or N m).

    Fixed step: the same per-interval kernel as tick-by-tick calls, so the results are
    bit for bit those of a plant ticked at ``times``. Adaptive: each run of equal
    commands is one error-controlled segment whose steps may span many output times,
    interpolated there (cubic Hermite). Rows of ``states_out``/``outputs_out`` receive
    the state and outputs at each time whose ``record`` flag is set, in order. The first
    adaptive step tries ``h_first`` (``h_max`` for a fresh run; the previous call's next
    step to continue a run split at a command change, step for step).
    Returns (status, index of the failing interval or -1, steps, rejected steps, rows,
    next adaptive step).
    """
    out = np.empty(L.N_OUT)
    steps = 0
    rejected = 0
    row = 0
    f = np.empty(L.N_STATE)
    n = times.shape[0]
    loaded = loads.shape[0] > 0
    if loaded:
        p[L.LOAD_TIME] = loads[0]
    bench_rhs(y, commands[0], p, edges, f, out)
    if record[0]:
        row = _record(y, out, states_out, outputs_out, row)
    if adaptive:
        out_times = np.empty(n)
        for i in range(n):
            out_times[i] = times[i]
        h_next = h_first
        i = 0
        while i < n - 1:
            j = i + 1
            while j < n - 1 and commands[j] == commands[i] and (not loaded
                                                                or loads[j] == loads[i]):
                j += 1
            if loaded:
                p[L.LOAD_TIME] = loads[i]
            m = 0
            for q in range(i + 1, j + 1):
                if record[q]:
                    m += 1
            sel = np.empty(m)
            m = 0
            for q in range(i + 1, j + 1):
                if record[q]:
                    sel[m] = times[q]
                    m += 1
            status, _, h_next, acc, rej, row = _dense_segment(
                y, times[i], times[j], commands[i], h_next, h_max, rtol, p, edges, sel, 0, m,
                states_out, outputs_out, row)
            steps += acc
            rejected += rej
            if status != OK:
                return status, i, steps, rejected, row, h_next
            i = j
        return OK, -1, steps, rejected, row, h_next
    scales, work, active, jac, w, piv = _workspace(p)
    for i in range(n - 1):
        if loaded:
            p[L.LOAD_TIME] = loads[i]
        status, _, taken = _fixed_interval(y, times[i], times[i + 1], h_max, commands[i], p,
                                           edges, out, scales, work, active, jac, w, piv)
        steps += taken
        if status != OK:
            return status, i, steps, rejected, row, h_max
        if record[i + 1]:
            changed = loaded and i + 2 < n and loads[i + 1] != loads[i]
            if changed:
                p[L.LOAD_TIME] = loads[i + 1]
            if i + 2 < n and (commands[i + 1] != commands[i] or changed):
                bench_rhs(y, commands[i + 1], p, edges, f, out)
            row = _record(y, out, states_out, outputs_out, row)
    return OK, -1, steps, rejected, row, h_max


def reference_atol(rtol: float = 1e-9) -> np.ndarray:
    """Absolute tolerances of every state for a tight reference integration (scipy).

    The dynamic states get ``rtol`` times their typical magnitude, the running
    integrals 1e-12 (m^3, J).
    """
    atol = np.full(L.N_STATE, 1e-12)
    atol[: L.N_DYN] = 100.0 * rtol * np.asarray(difference_scales())
    return atol
