"""Offline run of a scenario: the same plant, stimulus and PID as the node graph.

The loop is the lockstep loop of the graph, in one process: at each tick the
plant's state is sampled, the command for the tick is computed (stimulus value,
or the PID on the measurement), the sample is recorded and the plant advanced
one period holding the command. Stimulus discontinuities inside a tick are
landed on exactly by splitting the tick there (open loop). Times are kept in
integer nanoseconds so that 2.923 s is 2 923 000 000 ns, not a float near it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from typing import Protocol

import numpy as np

from hydrobench.config.scenario import Scenario
from hydrobench.control.pid import PID
from hydrobench.control.stimuli import event_times
from hydrobench.model import layout as L
from hydrobench.simulation.plant import Plant, Sample

NS = 1_000_000_000
SAMPLE_FIELDS = tuple(f.name for f in fields(Sample))
SINK_BLOCK = 1 << 14
"""Samples handed to a block sink at once."""


@dataclass
class Recording:
    """The recorded samples of a run as SI arrays, one per Sample field, plus setpoint."""

    actuator: str
    columns: dict[str, list[float] | np.ndarray] = field(default_factory=dict)

    def append(self, sample: Sample, setpoint: float) -> None:
        """Add one sample row."""
        for name in SAMPLE_FIELDS:
            self.columns.setdefault(name, []).append(getattr(sample, name))
        self.columns.setdefault("setpoint", []).append(setpoint)

    def __getitem__(self, name: str) -> np.ndarray:
        return np.asarray(self.columns[name])

    def samples(self) -> list[tuple[int, Sample, float | None]]:
        """(t_ns, sample, setpoint) rows, as a sink receives them."""
        return list(self.iter_samples())

    def iter_samples(self) -> Iterator[tuple[int, Sample, float | None]]:
        """The rows of ``samples`` one by one."""
        cols = {name: self[name] for name in SAMPLE_FIELDS}
        setpoints = self["setpoint"]
        for i in range(len(cols["time"])):
            sample = Sample(**{name: float(cols[name][i]) for name in SAMPLE_FIELDS})
            sp = float(setpoints[i])
            yield round(sample.time * NS), sample, None if np.isnan(sp) else sp

    def stamps_ns(self) -> np.ndarray:
        """Sample times in integer ns, as ``samples`` gives them."""
        return np.round(self["time"] * NS).astype(np.int64)


def open_loop_schedule(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times s, commands, recorded flags) of an open-loop run: the tick grid with the
    stimulus's discontinuities inserted, the stimulus held from each time to the next
    (zero-order hold per tick, exact at events), output ticks flagged."""
    period_ns = round(NS / scenario.rate)
    ticks = round(scenario.duration * scenario.rate)
    decimation = max(1, round(scenario.rate / scenario.output_rate))
    grid = np.arange(ticks + 1, dtype=np.int64) * period_ns
    events = np.array([round(t * NS) for t in event_times(scenario.stimulus, scenario.duration)],
                      dtype=np.int64)
    extra = events[(events % period_ns != 0) & (events < grid[-1])]
    load = scenario.load
    load_events = np.array([round(t * NS) for t in event_times(load, scenario.duration)]
                           if load is not None else [], dtype=np.int64)
    times_ns = np.union1d(np.union1d(grid, extra),
                          load_events[(load_events % period_ns != 0)
                                      & (load_events < grid[-1])])
    record = (times_ns % (period_ns * decimation) == 0) | (times_ns == grid[-1])
    times = times_ns / NS
    value = scenario.stimulus.value
    commands = np.array([value(t) for t in times])
    on_tick = times_ns % period_ns == 0
    last_tick_command = 0.0
    for i in range(len(times)):
        if on_tick[i]:
            last_tick_command = commands[i]
        elif times_ns[i] not in set(extra.tolist()):
            commands[i] = last_tick_command
    return times, commands, record


def _run_open_loop(scenario: Scenario, plant: Plant, sink: SampleSink | BlockSink | None
                   ) -> Recording:
    """The open-loop run in one compiled call; the samples then go to ``sink``."""
    times, commands, record = open_loop_schedule(scenario)
    columns = plant.run_schedule(times, commands, record)
    columns["setpoint"] = np.full(len(columns["time"]), np.nan)
    recording = Recording(plant.actuator, columns)
    write_block = getattr(sink, "write_block", None)
    if write_block is not None:
        t_ns = recording.stamps_ns()
        for lo in range(0, len(t_ns), SINK_BLOCK):
            part = slice(lo, lo + SINK_BLOCK)
            write_block(t_ns[part], {name: columns[name][part] for name in SAMPLE_FIELDS},
                        columns["setpoint"][part])
    elif sink is not None:
        for t_ns, sample, setpoint in recording.iter_samples():
            sink(t_ns, sample, setpoint)
    return recording


def _drive(scenario: Scenario) -> int:
    if scenario.circuit == "valve_test":
        return L.DRIVE_PORTS_HELD
    if scenario.circuit == "friction_test":
        return L.DRIVE_VELOCITY
    return L.DRIVE_VALVE


def make_plant(scenario: Scenario) -> Plant:
    """The scenario's plant, at rest under the stimulus's first command."""
    drive = _drive(scenario)
    held = None
    if drive != L.DRIVE_VALVE:
        held = (scenario.valve_test["pressure_a"], scenario.valve_test["pressure_b"])
    first = 0.0 if scenario.closed_loop else scenario.stimulus.value(0.0)
    return Plant(scenario.bench, drive=drive, held_pressures=held, initial_command=first,
                 load=scenario.load)


def measured_output(sample: Sample, circuit: str) -> float:
    """The controlled variable of a closed loop: position, angle or speed (SI)."""
    return sample.velocity if circuit == "motor_velocity_servo" else sample.position


class Progress:
    """A one-line progress bar on a terminal; silent when stderr is not a terminal."""

    def __init__(self, total: int, enabled: bool | None = None) -> None:
        self.total = max(total, 1)
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._shown = -1

    def update(self, done: int) -> None:
        """Show ``done`` of ``total`` (redrawn at most once per percent)."""
        if not self.enabled:
            return
        percent = 100 * done // self.total
        if percent != self._shown:
            self._shown = percent
            bar = "#" * (percent // 4)
            sys.stderr.write(f"\r[{bar:<25}] {percent:3d} %")
            sys.stderr.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled:
            sys.stderr.write("\n")


SampleSink = Callable[[int, Sample, float | None], None]
"""Receives each output sample: (t_ns, sample, setpoint or None)."""


class BlockSink(Protocol):
    """A sink that also takes a block of samples at once (``io.samples.BagSink``): the
    open-loop run hands it ``SINK_BLOCK`` samples a call instead of one."""

    def __call__(self, t_ns: int, sample: Sample, setpoint: float | None) -> None:
        """One sample."""

    def write_block(self, t_ns: np.ndarray, columns: Mapping[str, np.ndarray],
                    setpoints: np.ndarray) -> None:
        """Samples at ``t_ns`` (ns) as columns by Sample field; NaN setpoint: none."""


def run(scenario: Scenario, *, sink: SampleSink | BlockSink | None = None,
        method: str | None = None, progress: bool | None = None, plant: Plant | None = None
        ) -> Recording:
    """Run ``scenario`` as fast as possible; every output sample goes to ``sink`` too.

    ``method`` overrides the bench's solver method ('fixed' or 'adaptive').
    """
    plant = plant or make_plant(scenario)
    if method is not None:
        plant.integrator.method = method
    if scenario.controller is None:
        return _run_open_loop(scenario, plant, sink)
    period_ns = round(NS / scenario.rate)
    ticks = round(scenario.duration * scenario.rate)
    decimation = max(1, round(scenario.rate / scenario.output_rate))
    stimulus = scenario.stimulus
    events = [round(t * NS) for t in event_times(stimulus, scenario.duration)]
    pid = PID(scenario.controller, period_ns / NS) if scenario.controller else None
    recording = Recording(plant.actuator)
    bar = Progress(ticks, progress)
    event_index = 0
    command = plant.command
    for k in range(ticks + 1):
        t_ns = k * period_ns
        t = t_ns / NS
        sample = plant.sample()
        setpoint = stimulus.value(t) if pid is not None else None
        if pid is not None:
            command = pid.update(setpoint, measured_output(sample, scenario.circuit))
        else:
            command = stimulus.value(t)
        if k == ticks or k % decimation == 0:
            sample = Sample(**{**sample.__dict__, "command": command})
            recording.append(sample, np.nan if setpoint is None else setpoint)
            if sink is not None:
                sink(t_ns, sample, setpoint)
        if k == ticks:
            break
        end_ns = t_ns + period_ns
        while event_index < len(events) and events[event_index] <= t_ns:
            event_index += 1
        while pid is None and event_index < len(events) and events[event_index] < end_ns:
            event_ns = events[event_index]
            plant.advance(event_ns / NS, command)
            command = stimulus.value(event_ns / NS)
            event_index += 1
        plant.advance(end_ns / NS, command)
        if k % 100 == 0:
            bar.update(k)
    bar.update(ticks)
    bar.close()
    return recording
