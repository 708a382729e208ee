"""Shared fixtures: the shipped bench configuration and scenario paths."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config"
SCENARIOS = CONFIG / "scenarios"


@pytest.fixture(scope="session")
def shipped_bench() -> dict[str, Any]:
    """The validated SI bench of config/bench.yaml."""
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    return load(CONFIG / "bench.yaml", BENCH)


@pytest.fixture()
def bench(shipped_bench: dict[str, Any]) -> dict[str, Any]:
    """A private, modifiable copy of the shipped bench."""
    return copy.deepcopy(shipped_bench)
