"""Stimuli of a scenario: steps, ramp, sine, chirp, square wave, piecewise-linear table.

Each stimulus gives its value at a time (s) and the times of its discontinuities,
so that the integrators can land exactly on them (the slides' -2 V step happens
at 2.923 s, not one sample late). Values are SI (V for the valve, m, rad or
rad/s for a setpoint). Used by the offline run and by the signal node alike.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Steps:
    """``initial`` until the first step, then each (time, value) from its time on."""

    initial: float = 0.0
    steps: Sequence[tuple[float, float]] = ()
    _times: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        ordered = tuple(sorted((float(t), float(v)) for t, v in self.steps))
        object.__setattr__(self, "steps", ordered)
        object.__setattr__(self, "_times", tuple(t for t, _ in ordered))

    def value(self, t: float) -> float:
        """Value at time ``t`` s (a step at exactly ``t`` has happened)."""
        i = bisect.bisect_right(self._times, t)
        return self.initial if i == 0 else self.steps[i - 1][1]

    def events(self) -> tuple[float, ...]:
        """Times of the steps, s."""
        return self._times


@dataclass(frozen=True)
class Ramp:
    """``start_value`` until ``start``, linear to ``end_value`` at ``end``, then held."""

    start_value: float
    end_value: float
    start: float
    end: float

    def value(self, t: float) -> float:
        """Value at time ``t`` s."""
        if t <= self.start:
            return self.start_value
        if t >= self.end:
            return self.end_value
        return self.start_value + (self.end_value - self.start_value) * (
            (t - self.start) / (self.end - self.start))

    def events(self) -> tuple[float, ...]:
        """A ramp is continuous: no discontinuities."""
        return ()


@dataclass(frozen=True)
class Sine:
    """offset + amplitude * sin(2 pi f (t - start)) from ``start`` on, ``offset`` before."""

    amplitude: float
    frequency: float
    offset: float = 0.0
    start: float = 0.0

    def value(self, t: float) -> float:
        """Value at time ``t`` s."""
        if t < self.start:
            return self.offset
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * self.frequency
                                                       * (t - self.start))

    def events(self) -> tuple[float, ...]:
        """Continuous: no discontinuities."""
        return ()


@dataclass(frozen=True)
class Chirp:
    """Linear chirp from f0 to f1 Hz over ``duration`` s starting at ``start``."""

    amplitude: float
    f0: float
    f1: float
    duration: float
    offset: float = 0.0
    start: float = 0.0

    def value(self, t: float) -> float:
        """Value at time ``t`` s (phase = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 T)))."""
        tau = t - self.start
        if tau < 0.0 or tau > self.duration:
            return self.offset
        phase = 2.0 * math.pi * (self.f0 * tau + (self.f1 - self.f0) * tau * tau
                                 / (2.0 * self.duration))
        return self.offset + self.amplitude * math.sin(phase)

    def events(self) -> tuple[float, ...]:
        """The end of the sweep, where the value drops back to ``offset``."""
        return (self.start + self.duration,)


EDGE_TOLERANCE = 1e-9
"""Square wave: share of a half period within which a time counts as on the edge."""


@dataclass(frozen=True)
class Square:
    """offset +- amplitude, high for the first half of each period from ``start`` on."""

    amplitude: float
    frequency: float
    offset: float = 0.0
    start: float = 0.0
    stop: float = math.inf

    def value(self, t: float) -> float:
        """Value at time ``t`` s."""
        if t < self.start or t >= self.stop:
            return self.offset
        # half periods elapsed; a time within 1e-9 half periods of an edge (a tick on the
        # edge, or an events() instant, however the arithmetic rounds) is past it
        i = math.floor((t - self.start) * 2.0 * self.frequency + EDGE_TOLERANCE)
        return self.offset + (self.amplitude if i % 2 == 0 else -self.amplitude)

    def events(self, until: float = 0.0) -> tuple[float, ...]:
        """Switching instants up to ``until`` s (and ``stop``)."""
        end = min(until, self.stop)
        half = 0.5 / self.frequency
        n = max(0, int(math.floor((end - self.start) / half)) + 1)
        times = [self.start + i * half for i in range(n)]
        if math.isfinite(self.stop):
            times.append(self.stop)
        return tuple(times)


@dataclass(frozen=True)
class Table:
    """Piecewise-linear through (time, value) points, held beyond the ends."""

    times: Sequence[float]
    values: Sequence[float]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.values) or len(self.times) == 0:
            raise ValueError("a table needs as many values as times, at least one")
        if any(b < a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("table times must not decrease")

    def value(self, t: float) -> float:
        """Value at time ``t`` s by linear interpolation (a repeated time is a jump)."""
        i = bisect.bisect_right(self.times, t)
        if i == 0:
            return float(self.values[0])
        if i >= len(self.times):
            return float(self.values[-1])
        t0, t1 = self.times[i - 1], self.times[i]
        v0, v1 = self.values[i - 1], self.values[i]
        return float(v0 + (v1 - v0) * (t - t0) / (t1 - t0))

    def events(self) -> tuple[float, ...]:
        """Times where the table jumps (a time given twice)."""
        return tuple(a for a, b in zip(self.times, self.times[1:], strict=False) if a == b)


@dataclass(frozen=True)
class Sampled:
    """A measured signal (e.g. a recorded valve command) held between its samples."""

    times: np.ndarray
    values: np.ndarray

    def value(self, t: float) -> float:
        """The latest sample at or before ``t`` s (zero-order hold, as recorded)."""
        i = int(np.searchsorted(self.times, t, side="right"))
        return float(self.values[0] if i == 0 else self.values[i - 1])

    def events(self) -> tuple[float, ...]:
        """Sample instants where the value changes."""
        changes = np.nonzero(np.diff(self.values))[0] + 1
        return tuple(float(t) for t in self.times[changes])


Stimulus = Steps | Ramp | Sine | Chirp | Square | Table | Sampled


def event_times(stimulus: Stimulus, duration: float) -> list[float]:
    """Sorted discontinuity times of ``stimulus`` within (0, duration] s."""
    events = stimulus.events(duration) if isinstance(stimulus, Square) else stimulus.events()
    return sorted({t for t in events if 0.0 < t <= duration})
