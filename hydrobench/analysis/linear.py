"""Linear analysis of the bench: numerical Jacobian of bench_rhs, modes, hydraulic frequency.

The nonlinear model dy/dt = f(y, u) (:func:`hydrobench.model.bench.bench_rhs`) is
linearised at an operating point (the bench at rest, or in steady motion, under a constant
valve command; :meth:`hydrobench.simulation.plant.Plant.settle`) by central differences, giving
dx/dt = A x + B u, z = C x + D u over the dynamic states that the configuration uses.
Outputs are states (position, velocity, p_a, p_b, spool...) or algebraic outputs of
bench_rhs (q_a, q_b, effort...), differentiated the same way.

The hydraulic natural frequency of a cylinder (electrohydraulic paper, Eq. 12 and 13, after
Merritt)::

    w_h = 2 A sqrt(Be/(m V_t))                            symmetric cylinder, centred
    w_h^2 = Be (A_A^2/V_A + A_B^2/V_B)/m                  two chambers, any position
    zeta_h = (K_ce/A) sqrt(Be m/V_t) + b/(4 A) sqrt(V_t/(Be m))

and of a motor w_h^2 = eta_hm Be D^2 (1/V_A + 1/V_B)/J (same stiffness argument).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError
from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.model.valve import SPOOL_LIMIT_V
from hydrobench.solver.rosenbrock import _is_active

STATE_SIGNALS = {"position": L.X, "velocity": L.V, "p_a": L.PA, "p_b": L.PB, "spool": L.U,
                 "spool_rate": L.DU, "bristle": L.Z, "p_supply": L.PS}
OUTPUT_SIGNALS = {"q_a": L.OUT_QA, "q_b": L.OUT_QB, "q_supply": L.OUT_QP, "q_tank": L.OUT_QT,
                  "friction": L.OUT_FRICTION, "effort": L.OUT_EFFORT}
SIGNALS = (*STATE_SIGNALS, "p_load", *OUTPUT_SIGNALS)
"""Outputs a linear model (and a sweep) can give: states, p_load = p_a - p_b, algebraic."""

_LOOP_STATES = {-1: "pid_integral", -2: "pid_filter", -3: "loop_delay"}
_SCALES = {L.X: 1e-2, L.V: 1e-2, L.PA: 1e6, L.PB: 1e6, L.U: 1.0, L.DU: 100.0, L.Z: 1e-6,
           L.PS: 1e6, L.QPC: 1e-4}


def check_signal(name: str) -> str:
    """``name`` if it is a known output signal, else an AnalysisError listing them."""
    if name not in SIGNALS:
        raise AnalysisError(f"unknown signal {name!r}; choose from {', '.join(SIGNALS)}")
    return name


@dataclass(frozen=True)
class LinearModel:
    """dx/dt = A x + B u, z = C x + D u around (state0, command0); SI units.

    ``states`` are the layout indices of x; ``outputs`` the signal names of z's rows.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    states: tuple[int, ...]
    outputs: tuple[str, ...]
    state0: np.ndarray
    command0: float
    scales: np.ndarray = field(repr=False)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states of x."""
        return tuple(L.STATE_NAMES[j] if j >= 0 else _LOOP_STATES[j] for j in self.states)

    def frequency_response(self, output: str, frequencies: np.ndarray) -> np.ndarray:
        """Complex H(j 2 pi f) from the command (V) to ``output`` at ``frequencies`` Hz."""
        if output not in self.outputs:
            raise AnalysisError(f"output {output!r} not in the linear model ({self.outputs})")
        row = self.outputs.index(output)
        s = self.scales
        a = self.a * s[None, :] / s[:, None]
        b = self.b / s
        c = self.c[row] * s
        eye = np.eye(len(s))
        result = np.empty(len(frequencies), dtype=complex)
        for i, f in enumerate(np.asarray(frequencies, dtype=float)):
            x = np.linalg.solve(2j * math.pi * f * eye - a, b)
            result[i] = c @ x + self.d[row]
        return result

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A, 1/s."""
        s = self.scales
        return np.linalg.eigvals(self.a * s[None, :] / s[:, None])


def _evaluate(y: np.ndarray, u: float, p: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
    dy = np.empty(L.N_STATE)
    out = np.empty(L.N_OUT)
    bench_rhs(y, u, p, edges, dy, out)
    return dy, out


def _signal_row(name: str, fy: np.ndarray, outs: np.ndarray, y: np.ndarray) -> float:
    if name in STATE_SIGNALS:
        return float(y[STATE_SIGNALS[name]])
    if name == "p_load":
        return float(y[L.PA] - y[L.PB])
    return float(outs[OUTPUT_SIGNALS[name]])


def linearize(bench: dict[str, Any], command: float = 0.0, *,
              outputs: tuple[str, ...] = ("position", "velocity", "p_a", "p_b", "p_load",
                                          "spool", "q_a", "q_b", "effort"),
              relative_step: float = 1e-6) -> LinearModel:
    """Linear model of the bench (valve drive) at rest, or in steady motion, under ``command``.

    The operating point is the plant's rest state under the command (a cylinder moving at
    constant speed if the command opens the valve; its position stays where it starts).
    Central differences with steps ``relative_step`` times each state's typical magnitude.
    """
    from hydrobench.simulation.plant import Plant

    for name in outputs:
        check_signal(name)
    plant = Plant(bench, initial_command=command)
    p = plant.params
    edges = plant.integrator.edges
    y0 = plant.state.copy()
    u0 = min(max(float(command), -SPOOL_LIMIT_V), SPOOL_LIMIT_V)
    active = tuple(j for j in range(L.N_DYN) if _is_active(j, p))
    n = len(active)
    a = np.zeros((n, n))
    c = np.zeros((len(outputs), n))
    d = np.zeros(len(outputs))

    def rows(y: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray]:
        dy, out = _evaluate(y, u, p, edges)
        z = np.array([_signal_row(name, dy, out, y) for name in outputs])
        return dy[list(active)], z

    for col, j in enumerate(active):
        h = relative_step * max(abs(y0[j]), _SCALES[j])
        yp, ym = y0.copy(), y0.copy()
        yp[j] += h
        ym[j] -= h
        fp, zp = rows(yp, u0)
        fm, zm = rows(ym, u0)
        a[:, col] = (fp - fm) / (2.0 * h)
        c[:, col] = (zp - zm) / (2.0 * h)
    hu = relative_step * 10.0
    fp, zp = rows(y0, u0 + hu)
    fm, zm = rows(y0, u0 - hu)
    b = (fp - fm) / (2.0 * hu)
    d = (zp - zm) / (2.0 * hu)
    scales = np.array([_SCALES[j] for j in active])
    return LinearModel(a=a, b=b, c=c, d=d, states=active, outputs=tuple(outputs), state0=y0,
                       command0=float(command), scales=scales)


@dataclass(frozen=True)
class Mode:
    """One oscillatory mode (complex eigenvalue pair) of a linear model."""

    natural_frequency: float
    """w_n = |lambda|, rad/s"""
    damping: float
    """zeta = -Re(lambda)/|lambda|"""

    @property
    def damped_frequency(self) -> float:
        """w_d = w_n sqrt(1 - zeta^2), rad/s."""
        return self.natural_frequency * math.sqrt(max(0.0, 1.0 - self.damping ** 2))


def oscillatory_modes(model: LinearModel) -> list[Mode]:
    """Complex eigenvalue pairs of A, highest natural frequency first."""
    modes = []
    for lam in model.eigenvalues():
        if lam.imag > 1e-9 * max(1.0, abs(lam)):
            modes.append(Mode(float(abs(lam)), float(-lam.real / abs(lam))))
    return sorted(modes, key=lambda m: -m.natural_frequency)


def hydraulic_mode(model: LinearModel) -> Mode:
    """The actuator's hydraulic mode: the least damped complex pair of the model."""
    modes = oscillatory_modes(model)
    if not modes:
        raise AnalysisError("the linear model has no oscillatory mode (overdamped at this "
                            "operating point: at rest the smoothed Coulomb friction acts as a "
                            "damper FS/v_sgn; linearise with the friction off or in motion)")
    return min(modes, key=lambda m: m.damping)


def omega_h_symmetric(area: float, bulk_modulus: float, mass: float,
                      total_volume: float) -> float:
    """w_h = 2 A sqrt(Be/(m V_t)), rad/s (paper Eq. 12: equal areas, piston centred)."""
    return 2.0 * area * math.sqrt(bulk_modulus / (mass * total_volume))


def omega_h_two_chamber(bulk_modulus: float, mass: float, area_a: float, area_b: float,
                        volume_a: float, volume_b: float) -> float:
    """w_h = sqrt(Be (A_A^2/V_A + A_B^2/V_B)/m), rad/s (two oil springs in parallel)."""
    return math.sqrt(bulk_modulus * (area_a ** 2 / volume_a + area_b ** 2 / volume_b) / mass)


def damping_h(kce: float, area: float, bulk_modulus: float, mass: float, total_volume: float,
              viscous: float = 0.0) -> float:
    """zeta_h = (K_ce/A) sqrt(Be m/V_t) + b/(4A) sqrt(V_t/(Be m)) (paper Eq. 13; Merritt's
    viscous term). K_ce in m^3/(s Pa) (valve pressure gain plus leakage), b in N s/m."""
    return (kce / area * math.sqrt(bulk_modulus * mass / total_volume)
            + viscous / (4.0 * area) * math.sqrt(total_volume / (bulk_modulus * mass)))


def omega_h_motor(bulk_modulus: float, inertia: float, displacement: float, eta_hm: float,
                  volume_a: float, volume_b: float) -> float:
    """w_h = sqrt(eta_hm Be D^2 (1/V_A + 1/V_B)/J), rad/s, D in m^3/rad."""
    return math.sqrt(eta_hm * bulk_modulus * displacement ** 2 * (1.0 / volume_a + 1.0 / volume_b)
                     / inertia)


def formula_frequencies(bench: dict[str, Any], position: float | None = None) -> dict[str, float]:
    """The formulas' w_h (rad/s) for the bench's actuator at ``position`` (default as packed).

    Cylinder: 'two_chamber' always; 'symmetric' (Eq. 12) with A = A_A and V_t = V_A + V_B,
    exact only for equal areas and volumes. Motor: 'motor'.
    """
    from hydrobench.config.bench import placed_values
    from hydrobench.model.params import pack

    packed = pack(bench, placed_values(bench))
    p = packed.params
    beta = p[L.BETA]
    if packed.actuator == "motor":
        return {"motor": omega_h_motor(beta, p[L.INERTIA], p[L.DISPLACEMENT], p[L.ETA_HM],
                                       p[L.LINE_V_A], p[L.LINE_V_B])}
    x = packed.initial_state[L.X] if position is None else position
    v_a = p[L.V0_A] + p[L.AREA_A] * x
    v_b = p[L.V0_B] + p[L.AREA_B] * (p[L.STROKE] - x)
    return {
        "two_chamber": omega_h_two_chamber(beta, p[L.MASS], p[L.AREA_A], p[L.AREA_B], v_a, v_b),
        "symmetric": omega_h_symmetric(p[L.AREA_A], beta, p[L.MASS], v_a + v_b),
        "volume_a": v_a, "volume_b": v_b,
    }


@dataclass(frozen=True)
class Ringing:
    """Free oscillation of the nonlinear bench after a valve pulse."""

    time: np.ndarray
    signal: np.ndarray
    frequency: float
    """damped oscillation frequency, rad/s (from the extrema spacing)"""
    decay: float
    """log amplitude ratio per period (< 0: decaying)"""
    signal_name: str


def free_oscillation(bench: dict[str, Any], *, pulse: float = 1.0, width: float = 0.005,
                     duration: float = 0.2, rate: float = 20000.0) -> Ringing:
    """Ring the nonlinear bench: a valve pulse of ``pulse`` V for ``width`` s from rest, then
    the valve centred; the frequency of the load pressure's (p_a - p_b) free oscillation."""
    from hydrobench.analysis.tuning import analyse_oscillation
    from hydrobench.simulation.plant import Plant

    plant = Plant(bench, initial_command=0.0)
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / rate
    times = np.union1d(t, [width])
    commands = np.where(times < width, pulse, 0.0)
    record = np.isin(times, t)
    cols = plant.run_schedule(times, commands, record)
    load = cols["p_a"] - cols["p_b"]
    osc = analyse_oscillation(cols["time"], load, width, skip=1, tail=1.0)
    if osc is None:
        raise AnalysisError("no free oscillation after the valve pulse (friction holding the "
                            "piston? raise the pulse or switch the friction off)")
    return Ringing(cols["time"], load, 2.0 * math.pi / osc.period, osc.growth, "p_load")


def volume_orifice(volume: float = 2e-3, bulk_modulus: float = 1.6e9,
                   resistance: float = 1e9) -> dict[str, float]:
    """The slides' first-order volume-orifice system p/q = R/(tau s + 1): gain R (Pa s/m^3),
    capacitance C = V/Kf (m^3/Pa) and tau = R C (s), corner 1/tau rad/s."""
    from hydrobench.model.volume import first_order_time_constant

    if min(volume, bulk_modulus, resistance) <= 0.0:
        raise AnalysisError("volume, bulk modulus and resistance must be > 0")
    tau = first_order_time_constant(resistance, volume, bulk_modulus)
    return {"gain": resistance, "capacitance": volume / bulk_modulus, "tau": tau,
            "corner_rad_s": 1.0 / tau, "corner_hz": 1.0 / (2.0 * math.pi * tau)}


def volume_orifice_step(volume: float, bulk_modulus: float, resistance: float, flow: float,
                        times: np.ndarray) -> np.ndarray:
    """Pressure p(t) of the volume-orifice system after a flow step ``flow`` m^3/s at t = 0,
    integrated numerically from the continuity equation (chapter Eq. 2.23, the project's
    kernel) dp/dt = Kf/V (q - p/R), independent of the closed form p = R q (1 - e^-t/tau)."""
    from scipy.integrate import solve_ivp

    from hydrobench.model.volume import pressure_rate

    def rhs(_t: float, p: np.ndarray) -> list[float]:
        return [pressure_rate(bulk_modulus, volume, flow - p[0] / resistance, 0.0)]

    sol = solve_ivp(rhs, (0.0, float(times[-1])), [0.0], t_eval=times, rtol=1e-10,
                    atol=1e-6, method="LSODA")
    return sol.y[0]


def closed_loop(model: LinearModel, gains: Any, period: float, measured: str) -> LinearModel:
    """The servo loop around ``model`` with the PID ``gains`` as a continuous linear model
    from the setpoint (small signals: no output limits, no feedforward).

    The PID is u = Kp (b r - y) + Ki int(e) + Kd s/(Tf s + 1) (c r - y) (Tf = one period when
    0), and the sampled loop's average delay of half a period is a first-order Pade lag
    (1 - s h/4)/(1 + s h/4). Outputs: those of ``model`` and 'command'.
    """
    if measured not in model.outputs:
        raise AnalysisError(f"the linear model has no output {measured!r}")
    n = len(model.states)
    cy = model.c[model.outputs.index(measured)]
    if abs(model.d[model.outputs.index(measured)]) > 0.0:
        raise AnalysisError(f"{measured} depends directly on the command: no loop to close")
    tf = gains.derivative_filter if gains.derivative_filter > 0.0 else period
    kf = gains.kd / tf
    half = period / 4.0
    # states: plant x (n), integral xi, filter xf, Pade xq
    size = n + 3
    a = np.zeros((size, size))
    b = np.zeros(size)
    # controller output before the delay: u_c = g_x . x + g_i xi + g_f xf + g_r r
    g_x = -(gains.kp + kf) * cy
    g_i, g_f = gains.ki, -kf
    g_r = gains.kp * gains.setpoint_weight + kf * gains.derivative_setpoint_weight
    # delayed command u = -u_c + 2 xq, xq' = (u_c - xq)/half
    u_x, u_i, u_f, u_q, u_r = -g_x, -g_i, -g_f, 2.0, -g_r
    a[:n, :n] = model.a + np.outer(model.b, u_x)
    a[:n, n] = model.b * u_i
    a[:n, n + 1] = model.b * u_f
    a[:n, n + 2] = model.b * u_q
    b[:n] = model.b * u_r
    a[n, :n] = -cy                      # xi' = r - y
    b[n] = 1.0
    a[n + 1, :n] = -cy / tf             # xf' = (c r - y - xf)/Tf
    a[n + 1, n + 1] = -1.0 / tf
    b[n + 1] = gains.derivative_setpoint_weight / tf
    a[n + 2, :n] = g_x / half           # xq' = (u_c - xq)/half
    a[n + 2, n] = g_i / half
    a[n + 2, n + 1] = g_f / half
    a[n + 2, n + 2] = -1.0 / half
    b[n + 2] = g_r / half
    rows = len(model.outputs)
    c = np.zeros((rows + 1, size))
    d = np.zeros(rows + 1)
    c[:rows, :n] = model.c + np.outer(model.d, u_x)
    c[:rows, n] = model.d * u_i
    c[:rows, n + 1] = model.d * u_f
    c[:rows, n + 2] = model.d * u_q
    d[:rows] = model.d * u_r
    c[rows, :n], c[rows, n], c[rows, n + 1], c[rows, n + 2], d[rows] = u_x, u_i, u_f, u_q, u_r
    scales = np.concatenate([model.scales, [1e-3, 1e-3, 1.0]])
    return LinearModel(a=a, b=b, c=c, d=d, states=(*model.states, -1, -2, -3),
                       outputs=(*model.outputs, "command"), state0=model.state0,
                       command0=model.command0, scales=scales)
