"""The fixed-step ROS2 integrator: order 2, L-stability, projection, non-finite states."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrobench.circuits.stepper import StepperError, integrate
from hydrobench.model._jit import kernel

NO_INPUT = (np.array([0.0, 1.0]), np.zeros((1, 2)))


@kernel
def _forced(t, y, p, tt, uu, dy, out) -> None:
    """y' = -p0 y + sin(t)."""
    dy[0] = -p[0] * y[0] + math.sin(t)
    out[0] = 0.0


@kernel
def _stiff(t, y, p, tt, uu, dy, out) -> None:
    """y' = -1e9 (y - cos t)."""
    dy[0] = -1e9 * (y[0] - math.cos(t))
    out[0] = 0.0


@kernel
def _falling(t, y, p, tt, uu, dy, out) -> None:
    """y' = -1 (runs into the boundary y >= 0)."""
    dy[0] = -1.0
    out[0] = 0.0


@kernel
def _broken(t, y, p, tt, uu, dy, out) -> None:
    """A right-hand side that returns NaN."""
    dy[0] = math.nan
    out[0] = 0.0


@kernel
def _no_projection(y, p) -> None:
    """Leave the state as it is."""
    return


@kernel
def _floor(y, p) -> None:
    """The boundary y >= 0."""
    y[0] = max(y[0], 0.0)


def _run(rhs, project, y0: float, t_end: float, step: float, p: float = 2.0):  # noqa: ANN001, ANN202
    return integrate(rhs, project, np.array([y0]), np.array([p]), *NO_INPUT, t_end,
                     scales=np.array([1.0]), step=step)


def test_second_order_convergence_on_a_forced_linear_system() -> None:
    # y' = -2 y + sin(t), y(0) = 1: y = (2 sin t - cos t)/5 + 6/5 exp(-2 t)
    exact = (2 * math.sin(2.0) - math.cos(2.0)) / 5 + 1.2 * math.exp(-4.0)
    errors = [abs(_run(_forced, _no_projection, 1.0, 2.0, h)[1][-1, 0] - exact)
              for h in (0.02, 0.01, 0.005)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    assert min(orders) > 1.8


def test_l_stable_on_a_very_stiff_mode() -> None:
    # one 0.2 ms step must land on the slow manifold y = cos t, whatever the start
    t, y = _run(_stiff, _no_projection, 5.0, 0.02, 2e-4)
    assert np.all(np.abs(y[1:, 0] - np.cos(t[1:])) < 1e-3)


def test_projection_after_every_step_and_landing_on_t_end() -> None:
    t, y = _run(_falling, _floor, 1e-3, 0.0105, 2e-4)
    assert t[-1] == pytest.approx(0.0105, abs=1e-15)
    assert np.all(np.diff(t) > 0.0)
    assert np.all(y[:, 0] >= 0.0)
    assert y[-1, 0] == 0.0


def test_non_finite_state_raises() -> None:
    with pytest.raises(StepperError, match="non-finite"):
        _run(_broken, _no_projection, 0.0, 1e-3, 2e-4)
