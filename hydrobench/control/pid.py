"""Discrete PID controller, one implementation for the controller node and the tools.

Parallel form with setpoint weights b (proportional) and c (derivative)::

    u = Kp (b r - y) + I + D + Kff dr/dt,      I' = Ki (r - y)
    D = Kd d/dt[(c r - y)] filtered by 1 / (Tf s + 1)

Discretised for the loop period h: the integral by the exact integral of the
held error (I += Ki h e), the filtered derivative exactly, using
``s/(Tf s + 1) = (1 - 1/(Tf s + 1)) / Tf`` with the lag discretised by
``a = exp(-h / Tf)``. Output limits with anti-windup by conditional
integration ("clamping") or back-calculation with tracking time constant Tt
(I += h (Ki e + (u_sat - u) / Tt)). Gain changes are bumpless: the integral
absorbs the change of the proportional and derivative terms so the output does
not jump (Astrom & Hagglund, *Advanced PID Control*, ch. 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

ANTI_WINDUP = ("none", "clamping", "back_calculation")


@dataclass(frozen=True)
class PIDGains:
    """Gains and options of the PID (SI: output units per error unit, seconds)."""

    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.0
    derivative_filter: float = 0.0
    """Tf of the derivative's first-order filter, s (0: no filter)."""
    setpoint_weight: float = 1.0
    """b: proportional action on b r - y."""
    derivative_setpoint_weight: float = 0.0
    """c: derivative on c r - y (0: derivative on measurement only)."""
    feedforward: float = 0.0
    """Kff: output per unit of setpoint rate (velocity feedforward for position loops)."""
    output_min: float = -10.0
    output_max: float = 10.0
    anti_windup: str = "clamping"
    tracking_time: float = 0.0
    """Tt of back-calculation, s (0: sqrt(Ti Td) or Ti when Td = 0)."""

    def __post_init__(self) -> None:
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(f"anti_windup must be one of {ANTI_WINDUP}")
        if self.output_min >= self.output_max:
            raise ValueError("output_min must be below output_max")
        if self.derivative_filter < 0.0 or self.tracking_time < 0.0:
            raise ValueError("time constants must be >= 0")

    def tracking(self) -> float:
        """The back-calculation tracking time constant Tt, s."""
        if self.tracking_time > 0.0:
            return self.tracking_time
        if self.ki <= 0.0:
            return math.inf
        ti = self.kp / self.ki if self.kp > 0.0 else 1.0 / self.ki
        if self.kd > 0.0 and self.kp > 0.0:
            return math.sqrt(ti * self.kd / self.kp)
        return ti


class PID:
    """Discrete PID running at a fixed period ``period`` s."""

    def __init__(self, gains: PIDGains, period: float) -> None:
        if period <= 0.0:
            raise ValueError("period must be > 0")
        self.gains = gains
        self.period = float(period)
        self.reset()

    def reset(self, integral: float = 0.0) -> None:
        """Forget the past: integral set to ``integral``, filters restart at the next input."""
        self.integral = float(integral)
        self._lag: float | None = None
        self._last_setpoint: float | None = None
        self.output = 0.0
        self.saturated = False

    def _derivative_input(self, setpoint: float, measurement: float) -> float:
        return self.gains.derivative_setpoint_weight * setpoint - measurement

    def _derivative(self, signal: float) -> float:
        """Filtered derivative of ``signal`` (advancing the filter state)."""
        g = self.gains
        if g.kd == 0.0:
            return 0.0
        if self._lag is None:
            self._lag = signal
        if g.derivative_filter > 0.0:
            a = math.exp(-self.period / g.derivative_filter)
            self._lag = a * self._lag + (1.0 - a) * signal
            return g.kd * (signal - self._lag) / g.derivative_filter
        rate = (signal - self._lag) / self.period
        self._lag = signal
        return g.kd * rate

    def update(self, setpoint: float, measurement: float) -> float:
        """One period: the output for this sample, limited to the output range."""
        g = self.gains
        error = setpoint - measurement
        proportional = g.kp * (g.setpoint_weight * setpoint - measurement)
        derivative = self._derivative(self._derivative_input(setpoint, measurement))
        feedforward = 0.0
        if g.feedforward != 0.0 and self._last_setpoint is not None:
            feedforward = g.feedforward * (setpoint - self._last_setpoint) / self.period
        self._last_setpoint = setpoint
        raw = proportional + self.integral + derivative + feedforward
        limited = min(max(raw, g.output_min), g.output_max)
        self.saturated = limited != raw
        step = g.ki * self.period * error
        if g.anti_windup == "back_calculation":
            tt = g.tracking()
            if math.isfinite(tt):
                step += self.period * (limited - raw) / tt
            self.integral += step
        elif g.anti_windup == "clamping":
            pushing_out = (raw > g.output_max and step > 0.0) or (raw < g.output_min
                                                                  and step < 0.0)
            if not pushing_out:
                self.integral += step
        else:
            self.integral += step
        self._last_proportional = proportional
        self.output = limited
        return limited

    def set_gains(self, gains: PIDGains, setpoint: float, measurement: float) -> None:
        """Change gains without a bump: the integral takes up the proportional change."""
        old = self.gains
        delta = (old.kp * (old.setpoint_weight * setpoint - measurement)
                 - gains.kp * (gains.setpoint_weight * setpoint - measurement))
        self.integral += delta
        if gains.kd != old.kd or gains.derivative_filter != old.derivative_filter:
            self._lag = None if gains.kd == 0.0 else self._lag
        self.gains = gains

    def with_gains(self, **changes: float | str) -> PIDGains:
        """A copy of the current gains with ``changes`` applied."""
        return replace(self.gains, **changes)
