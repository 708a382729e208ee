"""Plant.sample (the scalar path the plant node reads at 1 kHz) equals a row of columns."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from hydrobench.model import layout as L
from hydrobench.model.valve import SPOOL_LIMIT_V
from hydrobench.simulation.plant import Plant


def _row(plant: Plant) -> dict[str, float]:
    """The current reading through the array path (columns of one row)."""
    columns = plant.columns(np.array([plant.time]), np.array([plant.command]),
                            plant.integrator.state[None, :], plant.integrator.outputs[None, :])
    return {name: float(values[0]) for name, values in columns.items()}


@pytest.mark.parametrize('drive', [L.DRIVE_VALVE, L.DRIVE_VELOCITY])
def test_sample_equals_the_columns_row(bench: dict[str, Any], drive: int) -> None:
    plant = Plant(bench, drive=drive)
    command = 3.0 if drive == L.DRIVE_VALVE else 0.01  # V, or m/s in the friction test
    for k in range(1, 40):
        plant.advance(k * 1e-3, command)
    sample = dataclasses.asdict(plant.sample())
    assert sample == _row(plant)
    assert all(type(value) is float for value in sample.values())
    if drive == L.DRIVE_VALVE:  # a moving, loaded state, not a trivial one
        assert sample['p_a'] != sample['p_b'] and sample['q_a'] != 0.0
    else:
        assert sample['velocity'] == command and sample['friction'] != 0.0


def test_sample_clips_the_spool_as_columns_does(bench: dict[str, Any]) -> None:
    plant = Plant(bench)
    plant.integrator.state[L.U] = 1.5 * SPOOL_LIMIT_V
    assert plant.sample().spool == SPOOL_LIMIT_V == _row(plant)['spool']
    plant.integrator.state[L.U] = -2.0 * SPOOL_LIMIT_V
    assert plant.sample().spool == -SPOOL_LIMIT_V == _row(plant)['spool']
