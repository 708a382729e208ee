"""Benchmark of the physics core: open_loop_step as fast as it runs, against a baseline.

Baseline: the very same model source (hydrobench/model, imported a second time with
the compiler switched off, so plain Python) handed to scipy's solve_ivp(LSODA),
integrated piecewise between the stimulus events. Candidates: `hydrobench simulate`'s
loop with the fixed-step (real-time) and the adaptive (offline) integrator, with and
without writing the bag. Accuracy: worst error of pA, pB and x against scipy Radau at
rtol 1e-9, as a share of each signal's full range.

Run: .venv/bin/python benchmarks/bench_core.py [--repeat 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "config" / "scenarios" / "open_loop_step.yaml"
PIECES = [(0.0, 2.923, 0.0), (2.923, 4.117, -2.0), (4.117, 6.0, 0.0)]
GRID = np.round(np.arange(0, 6001) * 1e-3, 9)


def pure_python_rhs():  # noqa: ANN201
    """bench_rhs of a second, uncompiled import of hydrobench.model (same source)."""
    saved = {k: v for k, v in sys.modules.items() if k.startswith("hydrobench.model")}
    for k in saved:
        del sys.modules[k]
    os.environ["HYDROBENCH_NO_JIT"] = "1"
    try:
        pure = importlib.import_module("hydrobench.model.bench")
        assert not importlib.import_module("hydrobench.model._jit").JIT_ENABLED
        return pure.bench_rhs
    finally:
        del os.environ["HYDROBENCH_NO_JIT"]
        for k in [k for k in sys.modules if k.startswith("hydrobench.model")]:
            del sys.modules[k]
        sys.modules.update(saved)


def integrate_piecewise(rhs, y0, method: str, rtol: float, atol) -> np.ndarray:  # noqa: ANN001
    """States on the 1 ms grid by solve_ivp, restarted at each stimulus event."""
    rows, y = [], y0.copy()
    for start, end, u in PIECES:
        inside = GRID[(GRID >= start) & (GRID <= end)]
        sol = solve_ivp(rhs, (start, end), y, method=method, rtol=rtol, atol=atol,
                        t_eval=inside, args=(u,))
        if not sol.success:
            raise RuntimeError(sol.message)
        rows.append(sol.y if end == 6.0 else sol.y[:, :-1])
        y = sol.y[:, -1]
    return np.concatenate(rows, axis=1)


def worst_errors(series: dict[str, np.ndarray], ref: np.ndarray) -> dict[str, float]:
    """Worst |error| of pA, pB, x as % of the reference's full range."""
    from hydrobench.model import layout as L

    out = {}
    for name, index in (("p_a", L.PA), ("p_b", L.PB), ("x", L.X)):
        out[name] = float(100 * np.max(np.abs(series[name] - ref[index])) / np.ptp(ref[index]))
    return out


def main() -> int:
    """Run the benchmark, print a table and optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="best of N runs")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()

    from hydrobench.config.scenario import load_scenario
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_sample
    from hydrobench.model import layout as L
    from hydrobench.model.bench import bench_rhs
    from hydrobench.simulation.offline import make_plant, run
    from hydrobench.solver.rosenbrock import reference_atol

    scenario = load_scenario(SCENARIO)
    sim_seconds = scenario.duration
    t0 = time.perf_counter()
    run(scenario, progress=False)
    run(scenario, method="adaptive", progress=False)
    warmup = time.perf_counter() - t0

    def best(fn) -> tuple[float, object]:  # noqa: ANN001
        times, result = [], None
        for _ in range(args.repeat):
            start = time.perf_counter()
            result = fn()
            times.append(time.perf_counter() - start)
        return min(times), result

    plant = make_plant(scenario)
    params, edges, y0 = plant.params, plant.integrator.edges, plant.state.copy()
    out = np.empty(L.N_OUT)

    def compiled(_t: float, y: np.ndarray, u: float) -> np.ndarray:
        dy = np.empty(L.N_STATE)
        bench_rhs(y, u, params, edges, dy, out)
        return dy

    atol_ref = reference_atol()
    reference = integrate_piecewise(compiled, y0, "Radau", 1e-9, atol_ref)

    pure_rhs = pure_python_rhs()

    def plain(_t: float, y: np.ndarray, u: float) -> np.ndarray:
        dy = np.empty(L.N_STATE)
        pure_rhs(y, u, params, edges, dy, np.empty(L.N_OUT))
        return dy

    atol_base = atol_ref * 1e3
    base_time, base_states = best(lambda: integrate_piecewise(plain, y0, "LSODA", 1e-6,
                                                              atol_base))
    figures = {"simulated_s": sim_seconds, "warmup_compile_s": warmup, "runs": {}}
    base = {"p_a": base_states[L.PA], "p_b": base_states[L.PB], "x": base_states[L.X]}
    figures["runs"]["baseline: plain Python + solve_ivp(LSODA, rtol 1e-6)"] = {
        "wall_s": base_time, "realtime_factor": sim_seconds / base_time,
        "error_pct_of_range": worst_errors(base, reference)}

    def with_bag(method: str):  # noqa: ANN202
        with tempfile.TemporaryDirectory() as tmp:
            with BagWriter(Path(tmp) / "bag") as writer:
                def sink(t_ns, sample, setpoint):  # noqa: ANN001, ANN202
                    write_sample(writer, t_ns, sample, "cylinder", setpoint)
                return run(scenario, sink=sink, method=method, progress=False)

    for label, method, bag in (("fixed step 0.2 ms (real-time integrator)", "fixed", False),
                               ("adaptive rtol 1e-5 (offline integrator)", "adaptive", False),
                               ("fixed step, writing the MCAP bag", "fixed", True),
                               ("adaptive, writing the MCAP bag", "adaptive", True)):
        def job(method: str = method, bag: bool = bag):  # noqa: ANN202
            return with_bag(method) if bag else run(scenario, method=method, progress=False)
        wall, rec = best(job)
        series = {"p_a": rec["p_a"], "p_b": rec["p_b"], "x": rec["position"]}
        figures["runs"][label] = {"wall_s": wall, "realtime_factor": sim_seconds / wall,
                                  "speedup_vs_baseline": base_time / wall,
                                  "error_pct_of_range": worst_errors(series, reference)}

    print(f"open_loop_step: {sim_seconds:g} s simulated, best of {args.repeat}; "
          f"first-call compile {warmup:.1f} s (cached on disk afterwards)")
    print(f"{'run':58s} {'wall s':>8s} {'x real time':>11s} {'x baseline':>10s} "
          f"{'max err % (pA, pB, x)':>24s}")
    for label, r in figures["runs"].items():
        err = r["error_pct_of_range"]
        speed = r.get("speedup_vs_baseline", 1.0)
        print(f"{label:58s} {r['wall_s']:8.3f} {r['realtime_factor']:11.1f} {speed:10.1f} "
              f"{err['p_a']:8.3f} {err['p_b']:7.3f} {err['x']:7.4f}")
    import summary

    for label, r in figures["runs"].items():
        if "speedup_vs_baseline" in r:
            summary.add("core", f"open_loop_step, {label}", r["realtime_factor"],
                        "x real time", baseline=f"plain Python + LSODA {base_time:.2f} s",
                        ratio=r["speedup_vs_baseline"])
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
