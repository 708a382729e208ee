"""The open-loop run integrates in a worker thread while its caller writes the chunks."""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

import hydrobench.simulation.offline as offline
from hydrobench.config.scenario import load_scenario
from hydrobench.simulation.plant import Plant, Sample
from hydrobench.solver.integrator import SolverError

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "open_loop_step.yaml"


class Blocks:
    """A block sink noting the first time of each block and the thread that wrote it."""

    def __init__(self) -> None:
        self.starts: list[int] = []
        self.threads: set[str] = set()

    def __call__(self, t_ns: int, sample: Sample, setpoint: float | None) -> None:
        raise AssertionError("an open-loop run hands blocks")

    def write_block(self, t_ns: np.ndarray, columns: Mapping[str, np.ndarray],
                    setpoints: np.ndarray) -> None:
        self.starts.append(int(t_ns[0]))
        self.threads.add(threading.current_thread().name)


def test_chunks_integrate_off_the_caller_thread_and_arrive_in_order(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(offline, "CHUNK_TICKS", 1000)
    integrated_on: set[str] = set()
    schedule = Plant.run_schedule

    def noted(self: Plant, *args: np.ndarray, **kwargs: bool) -> dict[str, np.ndarray]:
        integrated_on.add(threading.current_thread().name)
        return schedule(self, *args, **kwargs)

    monkeypatch.setattr(Plant, "run_schedule", noted)
    sink = Blocks()
    rec = offline.run(load_scenario(SCENARIO), sink=sink, progress=False)
    assert threading.current_thread().name not in integrated_on
    assert sink.threads == {threading.current_thread().name}
    # 6000 ticks in chunks of 125, 250, 500, then 1000 ticks (CHUNK_TICKS // 8, doubling)
    starts_ms = [0, 125, 375, 875, 1875, 2875, 3875, 4875, 5875]
    assert sink.starts == [t * 1_000_000 for t in starts_ms]
    assert len(rec["time"]) == 6001


def test_a_failing_chunk_stops_the_pipeline_where_the_serial_loop_stops(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunk 3 fails: chunks 1 and 2 reach the sink, chunk 4 is never integrated, and the
    solver's error reaches the caller."""
    monkeypatch.setattr(offline, "CHUNK_TICKS", 1000)
    calls: list[float] = []
    schedule = Plant.run_schedule

    def failing(self: Plant, times: np.ndarray, *args: np.ndarray,
                **kwargs: bool) -> dict[str, np.ndarray]:
        calls.append(float(times[0]))
        if len(calls) == 3:
            raise SolverError("injected", float(times[0]), self.state)
        return schedule(self, times, *args, **kwargs)

    monkeypatch.setattr(Plant, "run_schedule", failing)
    sink = Blocks()
    with pytest.raises(SolverError, match="injected"):
        offline.run(load_scenario(SCENARIO), sink=sink, progress=False)
    assert calls == [0.0, 0.125, 0.375]  # chunks of 125 and 250 ticks before the third
    assert sink.starts == [0, 125_000_000]
