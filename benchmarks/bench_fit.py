"""Benchmark of ``fit``: the batched Jacobian (default) against the central one, in one run.

Two cases, each fitted from starts off by x2 and x0.5 (alternately) of hidden values:

- ``crane4``: the 15 s, 100 Hz record of test/test_fit_synthetic.py (a load held by a
  counterbalance valve in line A, lowered, lifted; 0.2 bar and 20 um of noise, quantised),
  4 parameters (valve.nominal_flow, cylinder.load_force, the counterbalance's setting and
  pilot ratio).
- ``rig7``: two records of the hidden rig of test/test_rig_whole_range.py (the boom
  cylinder with a load table, the counterbalance valve with a damped pilot, the meter-in
  edge's dead band and progressive curve shape), lowered at 40 % and 90 % of the command
  range (6.5 s and 4 s at 100 Hz), its 6 parameters and the pilot's damping orifice.

Baselines, timed in the same process: one replay of the records (the model run each
residual evaluation costs), one whole-process ``hydrobench simulate`` of each record's
scenario (a subprocess each, as a user runs them), and the central-difference fit.

Every fit starts with no settled rest states kept (the rest-state cache, which would
otherwise hold the points an earlier run of the same fit tried, is emptied before each),
as a user's first fit of a record does. With ``--repeat N`` the batched fits (serial and
parallel, alternately) run N times each and their shortest wall time is reported (the
machine's other load only ever adds time); the central fit runs once.

Reported per case and method: the fit's wall time serial (and with ``--jobs`` local
processes for the batched one), the time in units of the baselines, the model runs,
the fitted values with their standard deviations, the largest difference between the two
methods' values in units of the batched fit's std, and the NRMSE per record and signal.

Run: nice .venv/bin/python benchmarks/bench_fit.py [--jobs 2] [--repeat 3] [--json out.json]
(the defaults: 2 jobs, 3 repeats)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))

RIG_EXTRA = ("lines.a.counterbalance.pilot_orifice", 0.04e-3)
"""The rig case's seventh parameter: the pilot's damping orifice (m)."""


def _crane4(tmp: Path) -> dict:
    import test_fit_synthetic as T

    from hydrobench.analysis.sensitivity import with_parameters

    sc = T.crane(tmp)
    keys = list(T.HIDDEN)
    start = with_parameters(sc, {k: f * T.HIDDEN[k] for k, f in zip(keys, T.FACTORS,
                                                                      strict=True)})
    return {"start": start, "records": [T.record(sc, T.HIDDEN, 1, T.SENSORS)],
            "keys": keys, "hidden": T.HIDDEN, "bounds": T.BOUNDS, "signals": None,
            "files": [Path(sc.file)]}


def _rig7(tmp: Path) -> dict:
    import test_rig_whole_range as R
    from test_fit_synthetic import quantised

    from hydrobench.analysis import fit as FT
    from hydrobench.analysis.sensitivity import with_parameters
    from hydrobench.config.parameters import get_value
    from hydrobench.simulation.offline import run

    scenarios = R._scenarios(tmp)
    first = scenarios[R.FIT_ON[0]]
    hidden = dict(R.HIDDEN)
    hidden["valve.edges.at.k_full"] = 1.3 * get_value(first.bench, "valve.edges.at.k_full")
    hidden[RIG_EXTRA[0]] = RIG_EXTRA[1]
    keys = list(hidden)
    records = []
    for seed, name in enumerate(R.FIT_ON):
        sc = scenarios[name]
        rec = run(with_parameters(sc, hidden), method="adaptive", progress=False)
        rng = np.random.default_rng(seed)
        data = {s: quantised(rec[s], 0.2e5, 0.05e5, rng) for s in ("p_a", "p_b", "p_port_a")}
        data["position"] = quantised(rec["position"], 2e-5, 1e-5, rng)
        records.append(FT.Measurement(rec["time"], rec["command"], data, name, scenario=sc))
    factors = (2.0, 0.5) * 4
    start = with_parameters(first, {k: f * hidden[k] for k, f in zip(keys, factors, strict=False)})
    return {"start": start, "records": records, "keys": keys, "hidden": hidden,
            "bounds": None, "signals": R.SIGNALS,
            "files": [Path(scenarios[n].file) for n in R.FIT_ON]}


def _simulate_seconds(files: list[Path], tmp: Path) -> float:
    """Wall time of one whole-process ``hydrobench simulate`` of each file, in turn."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    started = time.perf_counter()
    for k, path in enumerate(files):
        subprocess.run([sys.executable, "-m", "hydrobench", "simulate", str(path), "-o",
                        str(tmp / f"sim{k}"), "--overwrite", "--quiet"], check=True, env=env)
    return time.perf_counter() - started


def _cold_rest_cache() -> None:
    """Empty the cache of settled rest states (the kernels' cache stays)."""
    from hydrobench.model.cache import prune
    from hydrobench.simulation.plant import REST_CACHE

    prune(REST_CACHE, 0)


def _nrmse_worse(new: dict, old: dict) -> dict:
    """Per record and signal: how much larger the new fit's NRMSE is than the old one's,
    relative (negative: smaller)."""
    return {rec: {s: v / old[rec][s] - 1.0 for s, v in sig.items()}
            for rec, sig in new.items()}


def _case(case: dict, jobs: int, repeat: int, tmp: Path) -> dict:
    from hydrobench.analysis import fit as FT
    from hydrobench.analysis.parallel import Workers

    start, records, keys = case["start"], case["records"], case["keys"]
    for m in records:                                    # compile, warm up
        FT.replay(m.scenario or start, m)
    t0 = time.perf_counter()
    for m in records:
        FT.replay(m.scenario or start, m)
    one = time.perf_counter() - t0
    _simulate_seconds(case["files"], tmp)                # warm the caches
    simulate_s = _simulate_seconds(case["files"], tmp)
    plan = [("central", "central", 1)]
    parallel = [(f"batched_jobs{jobs}", "batched", jobs)] if jobs > 1 else []
    for _ in range(repeat):
        plan += [("batched", "batched", 1), *parallel]
    FT.fit(start, records, keys, bounds=case["bounds"], signals=case["signals"],
           max_evaluations=1)                            # the batched kernel's warm-up
    runs: dict[str, dict] = {}
    for label, jacobian, n in plan:
        _cold_rest_cache()
        t0 = time.perf_counter()
        res = FT.fit(start, records, keys, bounds=case["bounds"], signals=case["signals"],
                     jacobian=jacobian, workers=Workers(jobs=n))
        seconds = time.perf_counter() - t0
        if label in runs:
            runs[label]["all_s"].append(seconds)
            runs[label]["fit_s"] = min(runs[label]["all_s"])
            continue
        runs[label] = {
            "fit_s": seconds, "all_s": [seconds], "model_runs": res.evaluations,
            "message": res.message, "cost": res.cost_after,
            "fitted": dict(zip(keys, res.fitted.tolist(), strict=True)),
            "std": dict(zip(keys, res.std.tolist(), strict=True)),
            "worst_relative_error": max(abs(v / case["hidden"][k] - 1.0)
                                        for k, v in zip(keys, res.fitted, strict=True)),
            "nrmse_after": {r.name: r.nrmse_after for r in res.runs}}
    for run in runs.values():
        run["in_replays"] = run["fit_s"] / one
        run["in_simulates"] = run["fit_s"] / simulate_s
    new, old = runs["batched"], runs["central"]
    apart = max(abs(new["fitted"][k] - old["fitted"][k]) / new["std"][k] for k in keys)
    worse = _nrmse_worse(new["nrmse_after"], old["nrmse_after"])
    return {"samples": [len(m.time) for m in records], "parameters": len(keys),
            "replay_s": one, "simulate_s": simulate_s, "runs": runs,
            "speedup_batched_over_central": old["fit_s"] / new["fit_s"],
            "parallel_over_serial": runs.get(f"batched_jobs{jobs}", new)["fit_s"]
            / new["fit_s"],
            "methods_apart_in_std": apart,
            "nrmse_batched_over_central_minus_1": worse,
            "nrmse_worst_increase": max(v for sig in worse.values() for v in sig.values())}


def main() -> int:
    """Run the benchmark and print (or write) the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2,
                        help="local processes of the parallel fit (1: serial only)")
    parser.add_argument("--case", choices=("crane4", "rig7", "both"), default="both")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of each batched fit (the shortest is reported)")
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args()
    figures = {"load_average": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        for name, build in (("crane4", _crane4), ("rig7", _rig7)):
            if args.case in (name, "both"):
                folder = Path(tmp) / name
                folder.mkdir()
                figures[name] = _case(build(folder), args.jobs, args.repeat, folder)
    figures["load_average_after"] = os.getloadavg()
    print(json.dumps(figures, indent=1))
    import summary

    for name in ("crane4", "rig7"):
        if name not in figures:
            continue
        f = figures[name]
        for label, run in f["runs"].items():
            summary.add("fit", f"{name} {label}", run["fit_s"], "s",
                        baseline=f"simulate {f['simulate_s']:.2f} s, central fit "
                        f"{f['runs']['central']['fit_s']:.1f} s",
                        ratio=run["in_simulates"],
                        target="rig7: <= 10 simulates; crane4: <= 5 s")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
