"""The bench as one object: configuration in, ticks of the integrator, measurements out.

The plant node, ``hydrobench simulate`` and the analysis tools all use this
class, so they run the same model with the same integrator. No ROS here.
"""

from __future__ import annotations

import bisect
import struct
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.bench import placed_values
from hydrobench.control.stimuli import Stimulus, event_times
from hydrobench.model import layout as L
from hydrobench.model._jit import JIT_ENABLED, source_hash
from hydrobench.model.bench import bench_rhs
from hydrobench.model.cache import load_entry, make_key, release_file, store_entry
from hydrobench.model.errors import HydrobenchError
from hydrobench.model.params import pack
from hydrobench.model.valve import SPOOL_LIMIT_V
from hydrobench.solver import Integrator
from hydrobench.solver.rosenbrock import OK, _is_active, advance_adaptive, advance_fixed


@dataclass(frozen=True)
class Sample:
    """What the bench's sensors read at one instant, SI (pressures absolute Pa).

    The hydraulic nodes' pressures (:func:`node_readings`): ``p_a``/``p_b`` the chambers
    (motor lines), ``p_supply`` the pump outlet (the supply node, the valve's P port),
    ``p_port_a``/``p_port_b`` the directional valve's ports A/B (the chamber pressure when
    no line component sits between valve and chamber), ``p_pilot_a``/``p_pilot_b`` the
    pilot pressure a counterbalance valve in line A/B sees (the opposite valve port; behind
    a damping orifice the pilot volume's own pressure). A line without a counterbalance
    valve reports what a pilot there would see: the opposite valve port.
    """

    time: float
    command: float
    spool: float
    p_a: float
    p_b: float
    p_supply: float
    p_tank: float
    p_port_a: float
    p_port_b: float
    p_pilot_a: float
    p_pilot_b: float
    position: float
    velocity: float
    effort: float
    q_a: float
    q_b: float
    q_supply: float
    q_tank: float
    friction: float
    power: float
    work: float


SAMPLE_FIELDS = tuple(field.name for field in fields(Sample))
STATE_READINGS = (("p_a", L.PA), ("p_b", L.PB), ("p_supply", L.PS), ("position", L.X),
                  ("work", L.INT_WORK))
"""Sample fields read straight off the integrator's state: (field, state index)."""
OUTPUT_READINGS = (("effort", L.OUT_EFFORT), ("q_a", L.OUT_QA), ("q_b", L.OUT_QB),
                   ("q_supply", L.OUT_QP), ("q_tank", L.OUT_QT),
                   ("friction", L.OUT_FRICTION), ("power", L.OUT_POWER))
"""Sample fields read off the integrator's outputs: (field, output index)."""
NODE_FIELDS = ("p_port_a", "p_port_b", "p_pilot_a", "p_pilot_b")
"""Sample fields of the valve ports' and counterbalance pilots' nodes (node_readings)."""


def node_readings(params: np.ndarray) -> tuple[tuple[str, int], ...]:
    """(field, state index) of each NODE_FIELDS pressure for the bench ``params``, as
    model.bench.bench_rhs forms them: a valve port is the line node (layout.PNA/PNB) when
    a line component sits in that line, else the chamber (PA/PB); a counterbalance pilot is
    its damped pilot volume (PPA/PPB) with a damping orifice, else the opposite valve port
    (also the reading of a line without a counterbalance valve). Outside the valve drive
    (ports held, velocity imposed) no line component is in the circuit."""
    valve = params[L.DRIVE] == L.DRIVE_VALVE
    kinds = [int(params[base + L.LINE_KIND]) if valve else L.LINE_NONE
             for base in (L.LINE_A, L.LINE_B)]
    ports = [node if kind != L.LINE_NONE else chamber
             for kind, node, chamber in zip(kinds, L.LINE_NODE, (L.PA, L.PB), strict=True)]
    pilots = [damped if kind == L.LINE_COUNTERBALANCE and params[k] != 0.0 else opposite
              for kind, damped, k, opposite in zip(kinds, (L.PPA, L.PPB),
                                                   (L.PILOT_K_A, L.PILOT_K_B),
                                                   reversed(ports), strict=True)]
    return tuple(zip(NODE_FIELDS, (*ports, *pilots), strict=True))

REST_CACHE = "rest"
"""The cache (folder below model.cache.cache_root) of settled states, see Plant.settle."""
MARCH_S = 2.0
"""Simulated time of the march to rest (s), Plant._march_to_rest."""
MARCH_RTOL = 1e-6
"""Relative tolerance of the march's error-controlled steps (the root finder polishes
the marched state; test/test_march_to_rest.py checks it against Radau at 1e-10)."""
MARCH_FIRST_STEP = 1e-4
"""The march's first step (s)."""
MARCH_MAX_STEP = 0.01
"""The march's longest step (s)."""


@cache
def _code_version() -> bytes:
    """What a settled state depends on besides its inputs: the kernels' and the solvers'
    sources, this file (the root problem), numpy's and scipy's releases, the JIT switch.
    scipy's release is read from its version file: importing scipy takes 15 ms that a
    run with a cached rest state does not otherwise spend."""
    parts = (source_hash().encode(), Path(__file__).read_bytes(), np.__version__.encode(),
             release_file("scipy"), b"jit" if JIT_ENABLED else b"python")
    return make_key(parts)


NS = 1_000_000_000
"""ns per s: delayed commands and load steps land on the offline schedule's integer-ns grid
(simulation.offline.NS), so a dead time that is a whole number of ticks meets the ticks."""


def _on_ns(t: float) -> float:
    """``t`` s rounded to the integer-ns grid."""
    return round(t * NS) / NS


class Plant:
    """Valve, actuator and supply of one bench configuration, advanced tick by tick."""

    def __init__(self, bench: dict[str, Any], *, drive: int = L.DRIVE_VALVE,
                 held_pressures: tuple[float, float] | None = None,
                 initial_command: float = 0.0, load: Stimulus | None = None,
                 rest_guess: np.ndarray | None = None) -> None:
        """``load``: a load force (N, cylinder, opposing extension) or torque (N m, motor)
        in time, added to the bench's constant load and load table (the scenario's
        ``load:``); held over each tick like the command, its steps landed on exactly.
        ``rest_guess``: the rest state of a nearby bench (a fit's perturbed parameters),
        where :meth:`settle` starts its root finder (see there)."""
        packed = pack(bench, placed_values(bench))
        self.load = load
        self.actuator = packed.actuator
        params = packed.params.copy()
        state = packed.initial_state.copy()
        params[L.DRIVE] = drive
        if held_pressures is not None:
            p_atm = params[L.P_ATM]
            state[L.PA] = p_atm + held_pressures[0]
            state[L.PB] = p_atm + held_pressures[1]
        solver = bench["solver"]
        self.integrator = Integrator(params, packed.edges, state, method=solver["method"],
                                     step=solver["step"], rtol=solver["rtol"],
                                     max_step=solver["max_step"])
        self.command = float(initial_command)
        self._nodes = node_readings(self.integrator.params)  # line kinds, pilots: fixed
        valve = bench["valve"]
        self.dead_time = float(valve.get("dead_time") or 0.0)
        sensor = valve.get("spool_sensor") or {}
        self.spool_gain = float(sensor.get("gain", 1.0))
        self.spool_offset = float(sensor.get("offset", 0.0))
        self._applied = self._spool_input(initial_command)
        self._delayed: list[tuple[float, float]] = []
        self._load_events: list[float] = []
        self._load_horizon = 0.0
        if load is not None:
            self.integrator.params[L.LOAD_TIME] = load.value(0.0)
        init = bench["cylinder"] if self.actuator == "cylinder" else bench["motor"]
        given = init.get("initial_pressure_a") is not None or init.get(
            "initial_pressure_b") is not None
        if drive == L.DRIVE_VALVE and not given:
            self.settle(initial_command, rest_guess)
        self.integrator.evaluate(self._spool_input(initial_command))

    @property
    def params(self) -> np.ndarray:
        """The packed parameter vector (layout.N_PARAMS)."""
        return self.integrator.params

    @property
    def state(self) -> np.ndarray:
        """The integrator's state vector (layout.N_STATE), live."""
        return self.integrator.state

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return self.integrator.time

    def _spool_input(self, command: float) -> float:
        if self.params[L.DRIVE] == L.DRIVE_VELOCITY:
            return command
        return min(max(command, -SPOOL_LIMIT_V), SPOOL_LIMIT_V)

    def settle(self, command: float, guess: np.ndarray | None = None) -> None:
        """Start at rest under ``command``: the dynamic states (all but the position)
        solved for zero rate with a root finder; a leaking valve may leave a creep speed.

        With placed components (states from X_PRV on) the root finder starts from a
        march to rest (:meth:`_march_to_rest`); where a valve rests on its stop and the
        root finder cannot converge, the marched state is kept.

        The settled state is kept in the cache (``REST_CACHE``) under a hash of the
        parameters, edges, state, command and code (:func:`_code_version`); the next
        plant of the same bench reads exactly those floats back, without the root finder.

        ``guess``: the rest state of a nearby bench (a fit's parameters perturbed by
        0.1 %): the root finder starts there, without the march, to a tight tolerance
        (1e-12), so that the rest state moves smoothly with the parameters; nothing is
        cached. Where it does not converge the settle goes as without a guess.
        """
        if guess is not None and self._solve_near(command, guess):
            self.command = float(command)
            return
        parts = (_code_version(), self.params.tobytes(), self.integrator.edges.tobytes(),
                 self.state.tobytes(), struct.pack("<d", float(command)))
        key = make_key(parts)
        kept = load_entry(REST_CACHE, key)
        if kept is not None and len(kept) == self.state.nbytes:
            self.integrator.state[:] = np.frombuffer(kept, dtype=np.float64)
        else:
            self._solve_rest(command)
            store_entry(REST_CACHE, key, self.integrator.state.tobytes())
        self.command = float(command)

    _REST_SCALE = np.array([1e-2, 1e-2, 1e6, 1e6, 1.0, 1.0, 1e-5, 1e6, 1e-4, 1e-4, 1e-4,
                            1e6, 1e-4, 1e6, 1e-4, 1e-4, 1e-4, 1e6, 1e6, 1.0, 1.0])
    """Typical magnitude of each dynamic state, the root problem's scaling (SI)."""

    def _free_states(self) -> list[int]:
        """The states a rest state is solved for: the active dynamic ones but the
        position and the valve electronics (which rest at the command)."""
        electronics = (L.RAMP, L.PLAY)
        return [j for j in range(L.N_DYN)
                if j != L.X and j not in electronics and _is_active(j, self.params)]

    def _rest_residual(self, y: np.ndarray, free: list[int]) -> Any:
        """The scaled rates of the ``free`` states of ``y`` (written in place)."""
        p = self.params
        dy = np.empty(L.N_STATE)
        out = np.empty(L.N_OUT)
        scale = self._REST_SCALE[free]
        speed = [i for i, j in enumerate(free) if j == L.V]

        def residual(z: np.ndarray) -> np.ndarray:
            y[free] = z * scale
            bench_rhs(y, y[L.U], p, self.integrator.edges, dy, out)
            rate = dy[free].copy()
            rate[speed] *= p[L.MASS] if p[L.ACTUATOR] == 0.0 else p[L.INERTIA]
            return rate / scale

        return residual

    def _solve_rest(self, command: float) -> None:
        """The root problem of :meth:`settle`, its solution written to the state."""
        from scipy.optimize import root

        free = self._free_states()
        y = self.state.copy()
        # the valve electronics rest at the command (a backlash centred on it)
        y[L.U] = y[L.RAMP] = y[L.PLAY] = self._spool_input(command)
        scale = self._REST_SCALE[free]
        residual = self._rest_residual(y, free)
        start = y[free] / scale
        placed = bool(free) and free[-1] >= L.X_PRV
        if placed:
            start = self._march_to_rest(y, free, scale)
        sol = root(residual, start, method="hybr")
        if sol.success:
            y[free] = sol.x * scale
        elif placed:
            y[free] = start * scale
        else:
            raise HydrobenchError(f"could not find the bench's rest state: {sol.message}")
        self.integrator.state[:] = y

    def _solve_near(self, command: float, guess: np.ndarray) -> bool:
        """The root problem of :meth:`settle` from ``guess`` (its states at rest): True
        and the state written if it converged."""
        from scipy.optimize import root

        free = self._free_states()
        y = self.state.copy()
        y[L.U] = y[L.RAMP] = y[L.PLAY] = self._spool_input(command)
        scale = self._REST_SCALE[free]
        sol = root(self._rest_residual(y, free), np.asarray(guess)[free] / scale,
                   method="hybr", options={"xtol": 1e-12})
        if not sol.success:
            return False
        y[free] = sol.x * scale
        self.integrator.state[:] = y
        return True

    def _march_to_rest(self, y: np.ndarray, free: list[int], scale: np.ndarray) -> np.ndarray:
        """A start for the root finder with placed components: 2 s of the bench's own
        integrator with the piston held (its mass made huge, v = 0). The valves' openings
        rest on stops where the rate is not smooth, which a Newton start far away does not
        cross; the root finder then polishes the marched state.

        The march is error-controlled (MARCH_RTOL, steps up to MARCH_MAX_STEP) instead of
        10 000 fixed 0.2 ms steps, since a fit settles every parameter set it tries: 2-5 ms
        a march against 20-30 ms at the points of rig7's fit (benchmarks/bench_fit.py),
        where some held benches keep a valve oscillating for the whole 2 s (at rtol 1e-8
        that took 2 500-11 000 steps). Where it fails, 0.2 ms fixed steps march instead.
        """
        held = self.params.copy()
        held[L.MASS if held[L.ACTUATOR] == 0.0 else L.INERTIA] = 1e12
        out = np.empty(L.N_OUT)
        start = y.copy()
        start[L.V] = 0.0
        z = start.copy()
        status, *_ = advance_adaptive(z, 0.0, MARCH_S, MARCH_FIRST_STEP, MARCH_MAX_STEP,
                                      z[L.U], held, self.integrator.edges, MARCH_RTOL, out)
        if status != OK:
            z = start.copy()
            status, _, _ = advance_fixed(z, 0.0, MARCH_S, 2e-4, z[L.U], held,
                                         self.integrator.edges, out)
        if status != OK:
            return y[free] / scale
        return z[free] / scale

    @property
    def spool_imposed(self) -> bool:
        """True once :meth:`impose_spool` made the command the spool position."""
        return bool(self.params[L.SPOOL_IMPOSED])

    def impose_spool(self) -> None:
        """From now on the command is the spool position itself (V, the true one: map a
        measured reading back through the sensor,
        ``simulation.measured_input.measured_spool``): dead time, ramp, hysteresis
        and spool dynamics are bypassed, so the hydraulics are driven by a measured spool."""
        self.integrator.params[L.SPOOL_IMPOSED] = 1.0
        self._delayed.clear()
        self._applied = self._spool_input(self.command)
        self.integrator.evaluate(self._applied)

    def _delays(self) -> bool:
        return (self.dead_time > 0.0 and not self.spool_imposed
                and self.params[L.DRIVE] != L.DRIVE_VELOCITY)

    def advance(self, t_end: float, command: float) -> None:
        """Integrate to ``t_end`` s holding ``command`` (V; m/s in the friction test) and
        the load stimulus's value at the start (updated at its own steps on the way).

        With a dead time the valve receives the commands given ``dead_time`` s before:
        each new command is kept and applied at its own time plus the dead time."""
        self.command = float(command)
        start = self.integrator.time
        if self._delays():
            value = self._spool_input(command)
            last = self._delayed[-1][1] if self._delayed else self._applied
            if value != last:
                self._delayed.append((_on_ns(start + self.dead_time), value))
        else:
            self._applied = self._spool_input(command)
        events = [(t, None) for t, _ in self._delayed if t < t_end]
        if self.load is not None:
            self.integrator.params[L.LOAD_TIME] = self.load.value(start)
            if t_end > self._load_horizon:
                self._load_horizon = max(2.0 * self._load_horizon, t_end + 1.0)
                self._load_events = [_on_ns(t)
                                     for t in event_times(self.load, self._load_horizon)]
            first = bisect.bisect_right(self._load_events, start)
            for event in self._load_events[first:]:
                if event >= t_end:
                    break
                events.append((event, self.load))
        for event, source in sorted(events, key=lambda e: e[0]):
            if event > self.integrator.time:
                self.integrator.advance(event, self._applied)
            if source is None:
                self._applied = self._delayed.pop(0)[1]
            else:
                self.integrator.params[L.LOAD_TIME] = self.load.value(event)
        self.integrator.advance(t_end, self._applied)

    def set_supply_pressure(self, pressure_abs: float) -> None:
        """Impose the supply pressure (absolute Pa), e.g. a measured one."""
        self.integrator.state[L.PS] = pressure_abs

    def stick_spool(self, stuck: bool = True) -> None:
        """Freeze the spool where it is (a stuck-spool fault) or free it again."""
        self.integrator.params[L.SPOOL_STUCK] = 1.0 if stuck else 0.0

    def fail_pump(self) -> None:
        """The pump stops delivering (fixed or pressure-controlled pump)."""
        self.integrator.params[L.PUMP_FLOW] = 0.0
        self.integrator.params[L.PC_QMAX] = 0.0
        self.integrator.state[L.QPC] = 0.0

    def columns(self, times: np.ndarray, commands: np.ndarray, states: np.ndarray,
                outputs: np.ndarray) -> dict[str, np.ndarray]:
        """Sensor readings as arrays (one per Sample field) from integrator rows."""
        p = self.params
        velocity = commands if p[L.DRIVE] == L.DRIVE_VELOCITY else states[:, L.V]
        found = {
            "time": np.asarray(times, dtype=np.float64),
            "command": np.asarray(commands, dtype=np.float64),
            "spool": self.spool_gain * np.clip(
                commands if self.spool_imposed else states[:, L.U], -SPOOL_LIMIT_V,
                SPOOL_LIMIT_V) + self.spool_offset,
            "p_tank": np.full(len(times), p[L.P_TANK]),
            "velocity": np.asarray(velocity, dtype=np.float64),
        }
        found.update((name, states[:, i]) for name, i in STATE_READINGS)
        found.update((name, states[:, i]) for name, i in self._nodes)
        found.update((name, outputs[:, i]) for name, i in OUTPUT_READINGS)
        return {name: found[name] for name in SAMPLE_FIELDS}

    def run_schedule(self, times: np.ndarray, commands: np.ndarray,
                     record: np.ndarray, resume: bool = False) -> dict[str, np.ndarray]:
        """Advance through ``times`` holding ``commands`` (see Integrator.run_schedule,
        also for ``resume``) and return the recorded sensor readings as columns."""
        times = np.asarray(times, dtype=np.float64)
        commands = np.asarray(commands, dtype=np.float64)
        record = np.asarray(record, dtype=bool)
        run_times, applied, run_record, loads = self.schedule(times, commands, record)
        states, outputs = self.integrator.run_schedule(run_times, applied, run_record, loads,
                                                       resume)
        return self.columns(times[record], commands[record], states, outputs)

    def schedule(self, times: np.ndarray, commands: np.ndarray, record: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """What :meth:`run_schedule` hands the integrator for ``times``/``commands``/
        ``record`` (float64, bool): (times, valve inputs, record flags, load stimulus or
        None) as the valve sees them, behind its dead time; the plant's command and
        delayed commands move on to the schedule's end."""
        limited = commands if self.params[L.DRIVE] == L.DRIVE_VELOCITY else np.clip(
            commands, -SPOOL_LIMIT_V, SPOOL_LIMIT_V)
        run_times, applied, run_record = times, limited, record
        if self._delays():
            run_times, applied, run_record = self._delayed_schedule(times, limited, record)
        else:
            self._applied = float(limited[-1])
        loads = None
        if self.load is not None:
            loads = np.array([self.load.value(t) for t in run_times])
        self.command = float(commands[-1])
        return run_times, applied, run_record, loads

    def _delayed_schedule(self, times: np.ndarray, commands: np.ndarray, record: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The schedule the valve sees behind the dead time: ``times`` with each switch time
        plus the dead time merged in (so the result moves continuously with the dead time),
        the command given dead_time before held over each interval, recorded only at the
        original times flagged in ``record``. Commands due after the schedule's end are
        kept for the next call."""
        t0, t1 = float(times[0]), float(times[-1])
        shifted = np.round((times[:-1] + self.dead_time) * NS) / NS
        kept_t = np.array([t for t, _ in self._delayed])
        kept_v = np.array([v for _, v in self._delayed])
        event_t = np.concatenate((kept_t, shifted))
        event_v = np.concatenate((kept_v, commands[:-1]))
        inside = event_t[(event_t > t0) & (event_t < t1)]
        merged = np.unique(np.concatenate((times, inside)))
        idx = np.searchsorted(event_t, merged, side="right") - 1
        applied = np.where(idx >= 0, event_v[np.maximum(idx, 0)], self._applied)
        flags = np.zeros(len(merged), dtype=bool)
        flags[np.searchsorted(merged, times[record])] = True
        last = int(np.searchsorted(event_t, t1, side="right")) - 1
        if last >= 0:
            self._applied = float(event_v[last])
        self._delayed = [(float(t), float(v)) for t, v in
                         zip(event_t[last + 1:], event_v[last + 1:], strict=True)]
        return merged, applied, flags

    def sample(self) -> Sample:
        """The sensors' reading at the current time: ``columns`` for one row, in scalars
        (several times cheaper, which matters at 1 kHz)."""
        state = self.integrator.state.tolist()
        out = self.integrator.outputs.tolist()
        found = {name: state[i] for name, i in STATE_READINGS}
        found.update((name, state[i]) for name, i in self._nodes)
        found.update((name, out[i]) for name, i in OUTPUT_READINGS)
        command = self.command
        return Sample(
            time=self.time, command=command,
            spool=self.spool_gain * min(max(
                self._applied if self.spool_imposed else state[L.U], -SPOOL_LIMIT_V),
                SPOOL_LIMIT_V) + self.spool_offset,
            p_tank=float(self.params[L.P_TANK]),
            velocity=command if self.params[L.DRIVE] == L.DRIVE_VELOCITY else state[L.V],
            **found)
