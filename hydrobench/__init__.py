"""hydrobench: a fluid-power test bench (proportional valve, cylinder or motor, pump)
emulated in software that speaks ROS 2.

The Python API, for notebooks and scripts; the ``hydrobench`` command calls the same
functions (docs/api.md)::

    import hydrobench as hb
    run = hb.simulate("config/scenarios/open_loop_step.yaml",
                      overrides={"cylinder.mass": "50 kg"})
    run["p_a"], run.to_dataframe(), run.write_bag("bags/heavy")
    measured = hb.read_measurement("bench.csv", "bench_map.yaml")
    result = hb.compare(measured, run)

Names are imported on first use, so ``import hydrobench`` stays cheap.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_API = {
    "simulate": "hydrobench.simulation.runs",
    "Run": "hydrobench.simulation.runs",
    "load_scenario": "hydrobench.config.scenario",
    "Scenario": "hydrobench.config.scenario",
    "read_measurement": "hydrobench.io.measurements",
    "MeasuredRun": "hydrobench.io.measurements",
    "compare": ("hydrobench.analysis.compare", "compare_runs"),
    "Comparison": "hydrobench.analysis.compare",
    "fit": "hydrobench.analysis.fit",
    "compile_solver": ("hydrobench.solver.aot", "build"),
    "HydrobenchError": "hydrobench.model.errors",
    "ConfigError": "hydrobench.config.errors",
}

__all__ = [
    "Comparison",
    "ConfigError",
    "HydrobenchError",
    "MeasuredRun",
    "Run",
    "Scenario",
    "compare",
    "compile_solver",
    "fit",
    "load_scenario",
    "read_measurement",
    "simulate",
]

if TYPE_CHECKING:
    from hydrobench.analysis.compare import Comparison
    from hydrobench.analysis.compare import compare_runs as compare
    from hydrobench.analysis.fit import fit
    from hydrobench.config.errors import ConfigError
    from hydrobench.config.scenario import Scenario, load_scenario
    from hydrobench.io.measurements import MeasuredRun, read_measurement
    from hydrobench.model.errors import HydrobenchError
    from hydrobench.simulation.runs import Run, simulate
    from hydrobench.solver.aot import build as compile_solver


def __getattr__(name: str) -> Any:
    """Import an API name from the module that implements it, on first use (PEP 562)."""
    target = _API.get(name)
    if target is None:
        raise AttributeError(f"module 'hydrobench' has no attribute {name!r}")
    module, attribute = target if isinstance(target, tuple) else (target, name)
    value = getattr(import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
