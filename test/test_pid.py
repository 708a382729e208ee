"""The PID, feature by feature, against hand calculations and analytic responses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrobench.control.pid import PID, PIDError, PIDGains
from hydrobench.model.errors import HydrobenchError

H = 0.001  # s, the bench's 1 kHz loop


def run_open(pid: PID, setpoints: np.ndarray, measurements: np.ndarray) -> np.ndarray:
    """The PID's outputs for given input sequences (no plant)."""
    return np.array([pid.update(r, y) for r, y in zip(setpoints, measurements, strict=True)])


def first_order_loop(gains: PIDGains, setpoint: float, steps: int, h: float = 0.01,
                     change: tuple[int, PIDGains, bool] | None = None) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """Closed loop with the plant 1/(s + 1) discretised exactly (zero-order hold).

    ``change`` = (tick, new gains, bumpless): switch gains before that tick's update.
    """
    pid = PID(gains, h)
    a = math.exp(-h)
    y = 0.0
    ys, us = [], []
    for k in range(steps):
        if change is not None and k == change[0]:
            if change[2]:
                pid.set_gains(change[1], setpoint, y)
            else:
                pid.gains = change[1]
        u = pid.update(setpoint, y)
        ys.append(y)
        us.append(u)
        y = a * y + (1.0 - a) * u
    return np.array(ys), np.array(us)


def test_proportional_with_setpoint_weight() -> None:
    # u = Kp (b r - y) = 4 (0.5 * 2 - 0.25) = 3
    pid = PID(PIDGains(kp=4.0, setpoint_weight=0.5), H)
    assert pid.update(2.0, 0.25) == pytest.approx(3.0, abs=1e-12)
    assert pid.terms[1:] == (0.0, 0.0, 0.0)


def test_integral_is_the_sum_of_held_errors() -> None:
    # PI, constant error 0.5: u[k] = Kp e + Ki h k e = 1 + 0.05 k (Ki h e = 10 * 0.01 * 0.5)
    pid = PID(PIDGains(kp=2.0, ki=10.0), 0.01)
    u = run_open(pid, np.full(6, 1.0), np.full(6, 0.5))
    np.testing.assert_allclose(u, 1.0 + 0.05 * np.arange(6), rtol=0, atol=1e-12)


def test_p_and_pd_have_no_integral() -> None:
    pid = PID(PIDGains(kp=3.0, kd=0.1), H)
    u = run_open(pid, np.full(50, 1.0), np.zeros(50))
    assert pid.integral == 0.0
    np.testing.assert_allclose(u, 3.0, atol=1e-12)


def test_output_saturation() -> None:
    pid = PID(PIDGains(kp=100.0, output_min=-2.0, output_max=5.0), H)
    assert pid.update(1.0, 0.0) == 5.0 and pid.saturated
    assert pid.update(-1.0, 0.0) == -2.0 and pid.saturated
    assert pid.update(0.01, 0.0) == pytest.approx(1.0) and not pid.saturated


def test_derivative_of_a_ramp_is_exact_with_and_without_filter() -> None:
    # Measurement y = -m t, derivative on the measurement: D = Kd m (1 - exp(-t/Tf)), the
    # continuous filter's ramp response, and D = Kd m at once without filter.
    m, kd, tf = 3.0, 0.2, 0.01
    t = np.arange(40) * H
    pid = PID(PIDGains(kp=0.0, kd=kd, derivative_filter=tf), H)
    d = [pid.update(0.0, -m * tk) for tk in t]
    np.testing.assert_allclose(d, kd * m * (1.0 - np.exp(-t / tf)), rtol=1e-9, atol=1e-12)
    pid = PID(PIDGains(kp=0.0, kd=kd), H)
    d = [pid.update(0.0, -m * tk) for tk in t]
    assert d[0] == 0.0
    np.testing.assert_allclose(d[1:], kd * m, rtol=1e-9)


def sine_fit(t: np.ndarray, x: np.ndarray, w: float) -> complex:
    """Complex amplitude c of x = Re(c exp(j w t)) + offset, by least squares."""
    basis = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    (re_c, im_c, _), *_ = np.linalg.lstsq(basis, x, rcond=None)
    return complex(re_c, im_c)


def test_derivative_filter_attenuates_3db_at_its_corner() -> None:
    # A sine at w = 1/Tf through Kd s/(Tf s + 1): |D| = Kd w / sqrt(2), phase +45 deg.
    # The discrete-time deviation is O(w h) = 0.05 here: 0.5 % and 2 deg allowed.
    kd, tf = 0.5, 0.02
    w = 1.0 / tf
    t = np.arange(4000) * H
    r = np.sin(w * t)
    pid = PID(PIDGains(kp=0.0, kd=kd, derivative_filter=tf, derivative_setpoint_weight=1.0,
                       output_max=1e3, output_min=-1e3), H)
    d = run_open(pid, r, np.zeros_like(t))
    keep = t > 10 * tf
    ratio = sine_fit(t[keep], d[keep], w) / sine_fit(t[keep], r[keep], w)
    assert abs(ratio) / (kd * w) == pytest.approx(1.0 / math.sqrt(2.0), rel=5e-3)
    assert math.degrees(np.angle(ratio)) == pytest.approx(45.0, abs=2.0)


def test_derivative_on_measurement_has_no_setpoint_kick() -> None:
    kd, tf = 0.1, 0.005
    a = math.exp(-H / tf)
    on_measurement = PID(PIDGains(kp=0.0, kd=kd, derivative_filter=tf), H)
    on_error = PID(PIDGains(kp=0.0, kd=kd, derivative_filter=tf,
                            derivative_setpoint_weight=1.0, output_max=100.0), H)
    for pid in (on_measurement, on_error):
        pid.update(0.0, 0.0)
    assert on_measurement.update(1.0, 0.0) == 0.0
    # first period of a unit step on the error: D = (1 - a) Kd * 1/h
    assert on_error.update(1.0, 0.0) == pytest.approx((1.0 - a) * kd / H, rel=1e-12)


def test_velocity_feedforward_on_a_ramp() -> None:
    # r = m t: FF = Kff m from the second sample on (P off: kp = 0).
    pid = PID(PIDGains(kp=0.0, feedforward=0.8), H)
    u = run_open(pid, 0.05 * np.arange(10) * H, np.zeros(10))
    assert u[0] == 0.0
    np.testing.assert_allclose(u[1:], 0.8 * 0.05, rtol=1e-9)


def test_clamping_freezes_the_integral_while_pushing_out() -> None:
    pid = PID(PIDGains(kp=1.0, ki=100.0, output_max=1.5, anti_windup="clamping"), H)
    run_open(pid, np.full(100, 1.0), np.zeros(100))
    # integrates 0.1 per period of e = 1 until Kp e + I > 1.5, i.e. I reaches 0.5 + 0.1
    assert pid.integral == pytest.approx(0.6, abs=1e-9)
    pid.update(1.0, 1.2)  # error now negative: integration resumes, I -= 100 * h * 0.2
    assert pid.integral == pytest.approx(0.58, abs=1e-9)


def test_back_calculation_tracks_to_its_equilibrium() -> None:
    # Saturated with constant e: I' = Ki e + (u_max - Kp e - I)/Tt = 0 at
    # I* = u_max + Tt Ki e - Kp e = 2 + 0.05 * 40 * 1 - 3 = 1.
    kp, ki, tt, umax = 3.0, 40.0, 0.05, 2.0
    pid = PID(PIDGains(kp=kp, ki=ki, output_max=umax, anti_windup="back_calculation",
                       tracking_time=tt), H)
    run_open(pid, np.full(2000, 1.0), np.zeros(2000))
    assert pid.integral == pytest.approx(umax + tt * ki - kp, abs=1e-9)
    # Tt shorter than the period is still stable (exact exponential tracking), no overshoot
    pid = PID(PIDGains(kp=kp, ki=ki, output_max=umax, anti_windup="back_calculation",
                       tracking_time=1e-5), H)
    run_open(pid, np.full(5, 1.0), np.zeros(5))
    assert pid.integral == pytest.approx(umax + 1e-5 * ki - kp, abs=1e-6)


def test_default_tracking_time() -> None:
    assert PIDGains(kp=2.0, ki=4.0).tracking() == pytest.approx(0.5)              # Ti
    assert PIDGains(kp=2.0, ki=4.0, kd=0.2).tracking() == pytest.approx(math.sqrt(0.05))
    assert math.isinf(PIDGains(kp=2.0).tracking())


@pytest.mark.parametrize("anti_windup", ["clamping", "back_calculation"])
def test_anti_windup_recovers_faster_than_none(anti_windup: str) -> None:
    # 1/(s+1), PI, output limited to 1 (setpoint 0.9 needs 0.9 at rest): without anti-windup
    # the integral winds up during the saturated rise and the output overshoots longer.
    base = dict(kp=2.0, ki=8.0, output_min=-1.0, output_max=1.0)
    y_none, _ = first_order_loop(PIDGains(**base, anti_windup="none"), 0.9, 1000)
    y_aw, _ = first_order_loop(PIDGains(**base, anti_windup=anti_windup), 0.9, 1000)

    def settle(y: np.ndarray) -> float:
        outside = np.nonzero(np.abs(y - 0.9) > 0.02 * 0.9)[0]
        return (outside[-1] + 1) * 0.01

    assert y_aw.max() - 0.9 < 0.5 * (y_none.max() - 0.9)
    assert settle(y_aw) < 0.7 * settle(y_none)


def test_gain_change_at_rest_leaves_the_output_unchanged() -> None:
    # Constant r and y, PD -> PID with other gains: the next output equals the last one.
    pid = PID(PIDGains(kp=2.0, kd=0.05, derivative_filter=0.002), H)
    for _ in range(20):
        u = pid.update(1.0, 0.2)
    assert u == pytest.approx(1.6)
    pid.set_gains(PIDGains(kp=5.0, ki=0.0, kd=0.5, derivative_filter=0.01), 1.0, 0.2)
    assert pid.update(1.0, 0.2) == pytest.approx(1.6, abs=1e-12)


def test_gain_change_mid_run_leaves_no_bump() -> None:
    # Closed loop, still moving at the switch: bumpless keeps the output step at the switch
    # as small as the steps around it; a bare swap jumps by (Kp' - Kp) e.
    old = PIDGains(kp=1.0, ki=2.0, kd=0.05, derivative_filter=0.02, output_max=100.0)
    new = PIDGains(kp=4.0, ki=6.0, kd=0.2, derivative_filter=0.02, output_max=100.0)
    k = 60
    _, u_smooth = first_order_loop(old, 1.0, 120, change=(k, new, True))
    y_bare, u_bare = first_order_loop(old, 1.0, 120, change=(k, new, False))
    du = np.abs(np.diff(u_smooth))
    typical = max(du[k - 3], du[k + 2])
    assert du[k - 1] < 3.0 * typical
    assert abs(u_bare[k] - u_bare[k - 1]) > 10.0 * du[k - 1]
    assert abs(u_bare[k] - u_bare[k - 1]) == pytest.approx(3.0 * (1.0 - y_bare[k]), rel=0.3)


def test_reset_restarts_like_new() -> None:
    gains = PIDGains(kp=1.0, ki=5.0, kd=0.01, derivative_filter=0.003, feedforward=0.1)
    pid = PID(gains, H)
    rng = np.random.default_rng(1)
    r, y = rng.normal(size=30), rng.normal(size=30)
    first = run_open(pid, r, y)
    pid.reset()
    again = run_open(pid, r, y)
    np.testing.assert_array_equal(first, again)
    pid.reset(integral=0.7)
    assert pid.update(0.0, 0.0) == pytest.approx(0.7)


@pytest.mark.parametrize("changes", [
    {"anti_windup": "sometimes"}, {"output_min": 5.0, "output_max": 1.0},
    {"derivative_filter": -1.0}, {"kd": -0.1}, {"kp": float("nan")}, {"ki": "fast"},
])
def test_bad_gains_raise_a_project_error(changes: dict[str, object]) -> None:
    with pytest.raises(PIDError) as info:
        PIDGains(**changes)
    assert isinstance(info.value, HydrobenchError) and isinstance(info.value, ValueError)


def test_bad_period_raises_a_project_error() -> None:
    with pytest.raises(PIDError):
        PID(PIDGains(), 0.0)
