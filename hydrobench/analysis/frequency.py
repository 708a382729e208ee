"""Frequency responses measured in simulation: stepped sines and chirps, Bode read-outs.

A sweep excites the bench with sines (or one chirp) around an operating point and
estimates gain and phase from input and output, as the slides' "Frequency response" test
does on a real valve. The plant sees the command held between schedule points (zero-order
hold), so the input's fundamental is computed exactly from the held steps; the output's
from its samples by least squares (sine, cosine, offset and drift), over whole periods
after the transient. The Bode read-outs give the -45 deg and -90 deg frequencies, the
-3 dB bandwidth, and the spool time constant tau = 1/(2 pi f_-45) (chapter Eq. 2.128).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError

Experiment = Callable[[np.ndarray, np.ndarray], dict[str, np.ndarray]]
"""(times s, commands held from each time to the next) -> recorded signals at the times."""

Progress = Callable[[int, int], None]


def fundamental_held(times: np.ndarray, values: np.ndarray, frequency: float) -> complex:
    """Complex amplitude c (x = Re(c e^{j w t})) of a signal held at values[i] over
    [times[i], times[i+1]], projected exactly over [times[0], times[-1]] (whole periods)."""
    w = 2.0 * math.pi * frequency
    t = np.asarray(times, dtype=float)
    v = np.asarray(values, dtype=float)[:-1]
    span = t[-1] - t[0]
    integral = np.sum(v * (np.exp(-1j * w * t[:-1]) - np.exp(-1j * w * t[1:]))) / (1j * w)
    return complex(2.0 * integral / span)


def fundamental_samples(times: np.ndarray, values: np.ndarray, frequency: float) -> complex:
    """Complex amplitude c of samples x = Re(c e^{j w t}) + offset + drift t, least squares."""
    w = 2.0 * math.pi * frequency
    t = np.asarray(times, dtype=float)
    tc = t - t.mean()
    basis = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t), tc])
    coef, *_ = np.linalg.lstsq(basis, np.asarray(values, dtype=float), rcond=None)
    return complex(coef[0], coef[1])


@dataclass(frozen=True)
class FrequencyResponse:
    """H(j 2 pi f) at ``frequency`` Hz, from ``source`` ('linearize', 'sweep', 'chirp'...)."""

    frequency: np.ndarray
    response: np.ndarray
    source: str
    input: str = "command"
    output: str = ""

    @property
    def magnitude_db(self) -> np.ndarray:
        """20 log10 |H|, dB."""
        return 20.0 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped phase, degrees, taken to (-180, 180] at the lowest frequency."""
        phase = np.unwrap(np.angle(self.response))
        phase -= 2.0 * math.pi * round(phase[0] / (2.0 * math.pi))
        return np.degrees(phase)


def sine_sweep(experiment: Experiment, frequencies: np.ndarray, amplitude: float, *,
               offset: float = 0.0, outputs: tuple[str, ...], samples_per_period: int = 64,
               periods: int = 4, settle_periods: int = 3, settle_time: float = 0.05,
               progress: Progress | None = None) -> dict[str, FrequencyResponse]:
    """Stepped-sine estimate of the responses from the command to ``outputs``.

    For each frequency f: a fresh run of offset + amplitude sin(2 pi f t), held over
    1/(f samples_per_period) steps, for max(settle_periods/f, settle_time) rounded up to
    whole periods, then ``periods`` measured periods.
    """
    freqs = np.asarray(frequencies, dtype=float)
    if np.any(freqs <= 0.0) or amplitude == 0.0:
        raise AnalysisError("sweep frequencies must be > 0 Hz and the amplitude not 0")
    results = {name: np.empty(len(freqs), dtype=complex) for name in outputs}
    for i, f in enumerate(freqs):
        settle = max(settle_periods, math.ceil(settle_time * f))
        n_per = samples_per_period
        total = (settle + periods) * n_per
        t = np.arange(total + 1) / (f * n_per)
        u = offset + amplitude * np.sin(2.0 * math.pi * f * (t + 0.5 / (f * n_per)))
        rec = experiment(t, u)
        window = slice(settle * n_per, total + 1)
        u1 = fundamental_held(t[window], u[window], f)
        for name in outputs:
            results[name][i] = fundamental_samples(t[window], rec[name][window], f) / u1
        if progress:
            progress(i + 1, len(freqs))
    return {name: FrequencyResponse(freqs, h, "sweep", output=name)
            for name, h in results.items()}


def chirp_estimate(experiment: Experiment, f0: float, f1: float, amplitude: float, *,
                   offset: float = 0.0, outputs: tuple[str, ...], duration: float | None = None,
                   sample_rate: float | None = None,
                   frequencies: np.ndarray | None = None) -> dict[str, FrequencyResponse]:
    """Chirp estimate H = S_yu/S_uu (Welch cross-spectra) of the responses to ``outputs``.

    One run of a logarithmic chirp from f0 to f1 Hz (default duration 40/f0 s) sampled at
    ``sample_rate`` (default 40 f1); the estimate is corrected for the zero-order hold of the
    samples (delay h/2 and sinc(f h)) and interpolated at ``frequencies`` (default 30 points
    log-spaced between 2 f0 and f1/1.5).
    """
    from scipy.signal import chirp, csd, welch

    if not 0.0 < f0 < f1:
        raise AnalysisError("the chirp needs 0 < f0 < f1")
    rate = sample_rate or 40.0 * f1
    length = duration or 40.0 / f0
    t = np.arange(int(round(length * rate)) + 1) / rate
    u = offset + amplitude * chirp(t, f0, length, f1, method="logarithmic", phi=-90.0)
    rec = experiment(t, u)
    nper = min(len(t), int(2 ** math.ceil(math.log2(8.0 * rate / f0))))
    fw, suu = welch(u - offset, fs=rate, nperseg=nper)
    h = 1.0 / rate
    zoh = np.exp(-1j * math.pi * fw * h) * np.sinc(fw * h)
    if frequencies is None:
        frequencies = np.geomspace(2.0 * f0, f1 / 1.5, 30)
    out = {}
    for name in outputs:
        _, syu = csd(u - offset, rec[name] - rec[name][0], fs=rate, nperseg=nper)
        est = syu / np.where(suu > 0.0, suu, np.nan) / zoh
        re = np.interp(frequencies, fw, est.real)
        im = np.interp(frequencies, fw, est.imag)
        out[name] = FrequencyResponse(np.asarray(frequencies), re + 1j * im, "chirp",
                                      output=name)
    return out


def _crossing(f: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """First frequency where ``values`` falls through ``level`` (log-f interpolation)."""
    below = np.nonzero(values <= level)[0]
    if len(below) == 0 or below[0] == 0:
        return None
    i = below[0]
    x0, x1 = math.log(f[i - 1]), math.log(f[i])
    v0, v1 = values[i - 1], values[i]
    return float(math.exp(x0 + (level - v0) / (v1 - v0) * (x1 - x0)))


def bode_summary(fr: FrequencyResponse) -> dict[str, Any]:
    """-45 deg and -90 deg frequencies (Hz), -3 dB bandwidth (Hz) and tau = 1/(2 pi f_-45).

    The bandwidth is given for a response that is flat at the lowest frequencies (type 0:
    less than 1 dB change over the first half decade), else None; phases cross from above.
    """
    f = fr.frequency
    mag = fr.magnitude_db
    phase = fr.phase_deg
    f45 = _crossing(f, phase, -45.0)
    f90 = _crossing(f, phase, -90.0)
    low = f <= f[0] * math.sqrt(10.0)
    flat = len(f) > 1 and np.count_nonzero(low) >= 2 and abs(mag[low][-1] - mag[0]) < 1.0
    bandwidth = _crossing(f, mag, mag[0] - 3.0103) if flat else None
    return {
        "source": fr.source, "input": fr.input, "output": fr.output,
        "f_minus45_hz": f45, "f_minus90_hz": f90, "bandwidth_hz": bandwidth,
        "low_frequency_gain_db": float(mag[0]), "low_frequency_phase_deg": float(phase[0]),
        "tau_from_f45_s": None if f45 is None else 1.0 / (2.0 * math.pi * f45),
    }


def tau_from_point(frequency: float, *, phase_deg: float | None = None,
                   gain_db: float | None = None) -> float:
    """First-order time constant through one datasheet Bode point (Eq. 2.127's lag).

    From a phase: tau = tan(-phi)/w (-90 < phi < 0); from a gain relative to the static
    one: tau = sqrt(10^(-G/10) - 1)/w (G < 0 dB).
    """
    if not frequency > 0.0:
        raise AnalysisError("the datasheet frequency must be > 0 Hz")
    w = 2.0 * math.pi * frequency
    if (phase_deg is None) == (gain_db is None):
        raise AnalysisError("give either the phase or the gain of the datasheet point")
    if phase_deg is not None:
        if not -90.0 < phase_deg < 0.0:
            raise AnalysisError("a first-order lag's phase lies between -90 and 0 deg")
        return math.tan(math.radians(-phase_deg)) / w
    if not gain_db < 0.0:
        raise AnalysisError("a first-order lag's gain at a corner-side point is below 0 dB")
    return math.sqrt(10.0 ** (-gain_db / 10.0) - 1.0) / w


def first_order(frequencies: np.ndarray, tau: float, gain: float = 1.0) -> np.ndarray:
    """gain/(j w tau + 1) at ``frequencies`` Hz, the analytic spool or RC response."""
    return gain / (1j * 2.0 * math.pi * np.asarray(frequencies) * tau + 1.0)


def bench_experiment(bench: dict[str, Any], command0: float = 0.0) -> Experiment:
    """Open-loop experiment on the bench at rest (or steady motion) under ``command0``:
    the command schedule held step by step (compiled run), all signals recorded."""
    from hydrobench.simulation.plant import Plant

    def experiment(times: np.ndarray, commands: np.ndarray) -> dict[str, np.ndarray]:
        plant = Plant(bench, initial_command=command0)
        plant.integrator.time = float(times[0])
        cols = plant.run_schedule(times, commands, np.ones(len(times), dtype=bool))
        cols["p_load"] = cols["p_a"] - cols["p_b"]
        return cols

    return experiment


def setpoint_sweep(scenario: Any, frequencies: np.ndarray, amplitude: float, *,
                   gains: Any = None, start: float | None = None, bias: float = 0.0,
                   outputs: tuple[str, ...], periods: int = 4, settle_periods: int = 3,
                   settle_time: float = 0.1,
                   progress: Progress | None = None) -> dict[str, FrequencyResponse]:
    """Stepped-sine estimate of a servo's closed-loop responses from the setpoint.

    The scenario's loop (tick by tick at its rate, its PID or ``gains``) runs around the
    operating point ``start`` (default: the initial setpoint) with the bench at rest under
    ``bias`` V and the PID's integral starting there; the setpoint is start + amplitude
    sin(2 pi f t). Fundamentals of setpoint and outputs by least squares over whole periods
    after the transient (both are samples of the discrete loop).
    """
    from hydrobench.analysis.tuning import servo_step
    from hydrobench.control.pid import PID
    from hydrobench.model import layout as L
    from hydrobench.simulation.plant import Plant

    r_init, _ = servo_step(scenario)
    r0 = r_init if start is None else float(start)
    gains = gains or scenario.controller
    rate = scenario.rate
    index = L.V if scenario.circuit == "motor_velocity_servo" else L.X
    freqs = np.asarray(frequencies, dtype=float)
    if np.any(freqs <= 0.0) or np.any(freqs >= rate / 4.0) or amplitude == 0.0:
        raise AnalysisError(f"setpoint sweep frequencies must lie in (0, {rate / 4:g}) Hz and "
                            "the amplitude must not be 0")
    results = {name: np.empty(len(freqs), dtype=complex) for name in outputs}
    for i, f in enumerate(freqs):
        settle = max(settle_periods / f, settle_time)
        n = int(math.ceil((settle + periods / f) * rate)) + 1
        t = np.arange(n) / rate
        r = r0 + amplitude * np.sin(2.0 * math.pi * f * t)
        plant = Plant(scenario.bench, initial_command=bias)
        pid = PID(gains, 1.0 / rate)
        pid.reset(integral=bias)
        rows: dict[str, list[float]] = {name: [] for name in outputs}
        for k in range(n):
            sample = plant.sample()
            u = pid.update(r[k], float(plant.state[index]))
            for name in outputs:
                rows[name].append(u if name == "command" else (
                    sample.p_a - sample.p_b if name == "p_load" else getattr(sample, name)))
            plant.advance((k + 1) / rate, u)
        window = t >= t[-1] - periods / f
        r1 = fundamental_samples(t[window], r[window], f)
        for name in outputs:
            results[name][i] = fundamental_samples(t[window], np.asarray(rows[name])[window],
                                                   f) / r1
        if progress:
            progress(i + 1, len(freqs))
    return {name: FrequencyResponse(freqs, h, "sweep", input="setpoint", output=name)
            for name, h in results.items()}
