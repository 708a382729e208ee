"""Discrete PID controller, one implementation for the controller node and the tools.

Parallel form with setpoint weights b (proportional) and c (derivative)::

    u = Kp (b r - y) + I + D + Kff dr/dt,      I' = Ki (r - y)
    D = Kd s/(Tf s + 1) [c r - y]

P, PI, PD and PID are the cases Ki = 0 and/or Kd = 0; c = 0 puts the derivative on the
measurement only (no derivative kick on setpoint steps), c = 1 on the error.

Discretisation for the loop period h (samples k, output held until the next sample):

* integral: I[k+1] = I[k] + Ki h e[k], the exact integral of the held error; u[k] uses
  I[k], so a step of the error moves u at once only through the proportional term;
* derivative: the exact response of Kd s/(Tf s + 1) to the derivative input interpolated
  linearly between samples (ramp-invariant): D[k] = a D[k-1] + (1 - a) Kd (s[k] - s[k-1])/h
  with a = exp(-h/Tf). A ramp of slope m gives exactly D = Kd m, and Tf -> 0 tends to the
  backward difference, which is what Tf = 0 uses;
* feedforward: Kff (r[k] - r[k-1])/h, the setpoint's rate (velocity feedforward of a
  position loop); a setpoint step gives a one-period pulse, ramps give Kff times their slope.

Output limits with anti-windup (Astrom & Hagglund, *Advanced PID Control*, sec. 3.5):
``none``; ``clamping`` (conditional integration: the integral is frozen while the output
is saturated and the error would drive it further out); ``back_calculation`` with the
tracking time constant Tt, I' = Ki e + (u_sat - u)/Tt, integrated exactly over the period
while saturated (I moves by Tt (1 - exp(-h/Tt)) times that rate), so that any Tt > 0 is
stable. Gain changes are bumpless: the integral absorbs the change of the proportional,
derivative and feedforward terms at the switching instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from hydrobench.model.errors import HydrobenchError

ANTI_WINDUP = ("none", "clamping", "back_calculation")


class PIDError(HydrobenchError, ValueError):
    """Invalid PID gains or period (a ValueError too, for callers that catch that)."""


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
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "anti_windup":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PIDError(f"PID gain {f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise PIDError(f"PID gain {f.name} must be finite, got {value!r}")
        if self.anti_windup not in ANTI_WINDUP:
            raise PIDError(f"anti_windup must be one of {ANTI_WINDUP}, got {self.anti_windup!r}")
        if self.output_min >= self.output_max:
            raise PIDError("output_min must be below output_max")
        if self.ki < 0.0 or self.kd < 0.0:
            raise PIDError("ki and kd must be >= 0 (change the sign of kp for a reverse loop)")
        if self.derivative_filter < 0.0 or self.tracking_time < 0.0:
            raise PIDError("time constants must be >= 0")

    @property
    def ti(self) -> float:
        """Integral time Ti = Kp/Ki, s (inf without integral action)."""
        return self.kp / self.ki if self.ki > 0.0 and self.kp != 0.0 else math.inf

    @property
    def td(self) -> float:
        """Derivative time Td = Kd/Kp, s (0 without derivative action)."""
        return self.kd / self.kp if self.kp != 0.0 else 0.0

    def tracking(self) -> float:
        """The back-calculation tracking time constant Tt, s (inf: no integral to track)."""
        if self.tracking_time > 0.0:
            return self.tracking_time
        if self.ki <= 0.0:
            return math.inf
        ti = abs(self.kp) / self.ki if self.kp != 0.0 else 1.0 / self.ki
        if self.kd > 0.0 and self.kp != 0.0:
            return math.sqrt(ti * self.kd / abs(self.kp))
        return ti


class PID:
    """Discrete PID running at a fixed period ``period`` s.

    After each :meth:`update`, ``terms`` holds (P, I, D, FF) of that output (I before the
    period's integration), ``output`` the limited output and ``saturated`` whether it was cut.
    """

    def __init__(self, gains: PIDGains, period: float) -> None:
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
            raise PIDError(f"PID period must be a finite number > 0 s, got {period!r}")
        self.gains = gains
        self.period = float(period)
        self.reset()

    def reset(self, integral: float = 0.0) -> None:
        """Forget the past: integral set to ``integral``, filters restart at the next input."""
        self.integral = float(integral)
        self._signal: float | None = None
        self._rate = 0.0
        self._last_setpoint: float | None = None
        self._last_measurement: float | None = None
        self._setpoint_rate = 0.0
        self.output = 0.0
        self.saturated = False
        self.terms = (0.0, self.integral, 0.0, 0.0)

    def _filtered_rate(self, signal: float) -> float:
        """Advance the derivative filter with ``signal``; its filtered rate, units/s."""
        if self._signal is None:
            self._signal = signal
            self._rate = 0.0
            return 0.0
        slope = (signal - self._signal) / self.period
        self._signal = signal
        tf = self.gains.derivative_filter
        if tf > 0.0:
            a = math.exp(-self.period / tf)
            self._rate = a * self._rate + (1.0 - a) * slope
        else:
            self._rate = slope
        return self._rate

    def update(self, setpoint: float, measurement: float) -> float:
        """One period: the output for this sample, limited to the output range."""
        g = self.gains
        error = setpoint - measurement
        proportional = g.kp * (g.setpoint_weight * setpoint - measurement)
        derivative = g.kd * self._filtered_rate(g.derivative_setpoint_weight * setpoint
                                                - measurement)
        if self._last_setpoint is not None:
            self._setpoint_rate = (setpoint - self._last_setpoint) / self.period
        self._last_setpoint = setpoint
        self._last_measurement = measurement
        feedforward = g.feedforward * self._setpoint_rate
        raw = proportional + self.integral + derivative + feedforward
        limited = min(max(raw, g.output_min), g.output_max)
        self.saturated = limited != raw
        self.terms = (proportional, self.integral, derivative, feedforward)
        rate = g.ki * error
        if not self.saturated or g.anti_windup == "none":
            self.integral += self.period * rate
        elif g.anti_windup == "clamping":
            if not ((raw > g.output_max and rate > 0.0) or (raw < g.output_min and rate < 0.0)):
                self.integral += self.period * rate
        else:
            tt = g.tracking()
            if math.isfinite(tt):
                rate += (limited - raw) / tt
                self.integral += tt * -math.expm1(-self.period / tt) * rate
            else:
                self.integral += self.period * rate
        self.output = limited
        return limited

    def set_gains(self, gains: PIDGains, setpoint: float, measurement: float) -> None:
        """Change gains without a bump at (``setpoint``, ``measurement``): the integral takes
        up the change of the proportional, derivative and feedforward terms."""
        old = self.gains
        delta = (old.kp * (old.setpoint_weight * setpoint - measurement)
                 - gains.kp * (gains.setpoint_weight * setpoint - measurement))
        delta += (old.kd - gains.kd) * self._rate
        delta += (old.feedforward - gains.feedforward) * self._setpoint_rate
        self.integral += delta
        if (gains.derivative_setpoint_weight != old.derivative_setpoint_weight
                and self._last_setpoint is not None and self._last_measurement is not None):
            self._signal = (gains.derivative_setpoint_weight * self._last_setpoint
                            - self._last_measurement)
        self.gains = gains

    def with_gains(self, **changes: float | str) -> PIDGains:
        """A copy of the current gains with ``changes`` applied."""
        return replace(self.gains, **changes)
