"""Benchmark of ``fit``: a 15 s, 100 Hz record with 4 parameters, serial and with workers.

The record is the synthetic crane of test/test_fit_synthetic.py (a load held by a
counterbalance valve in line A, lowered, lifted; 0.2 bar and 20 um of noise, quantised),
fitted for valve.nominal_flow, cylinder.load_force, lines.a.counterbalance.setting and
.pilot_ratio from starting values off by x2 and x0.5. Baseline: one replay of the
record (the model run each residual evaluation costs), timed in the same process, and the
serial fit. Reported per worker count (1: serial, then ``--jobs`` local processes, as
``fit --jobs``): the fit's wall time, fits per second, the speed-up over serial, its model
runs, the time in units of one replay, the worst relative error of the fitted values.

Run: .venv/bin/python benchmarks/bench_fit.py [--jobs 2] [--repeat 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))


def main() -> int:
    """Run the benchmark and print (or write) the figures."""
    import test_fit_synthetic as T

    from hydrobench.analysis import fit as FT
    from hydrobench.analysis.parallel import Workers
    from hydrobench.analysis.sensitivity import with_parameters

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=2,
                        help="local processes of the parallel fit (1: serial only)")
    parser.add_argument("--json", help="write the figures to this JSON file")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        sc = T.crane(Path(tmp))
        measured = T.record(sc, T.HIDDEN, 1, T.SENSORS)
        keys = list(T.HIDDEN)
        start = with_parameters(sc, {k: f * T.HIDDEN[k]
                                     for k, f in zip(keys, T.FACTORS, strict=True)})
        FT.replay(start, measured)                                   # compile, warm up
        t0 = time.perf_counter()
        for _ in range(3):
            FT.replay(start, measured)
        one = (time.perf_counter() - t0) / 3
        per_workers = {}
        for jobs in sorted({1, args.jobs}):
            runs = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                res = FT.fit(start, measured, keys, bounds=T.BOUNDS,
                             workers=Workers(jobs=jobs))
                runs.append((time.perf_counter() - t0, res))
            per_workers[jobs] = min(runs, key=lambda r: r[0])
    serial_s = per_workers[1][0]
    figures = {"samples": len(measured.time), "parameters": len(keys), "one_replay_s": one,
               "workers": {}}
    for jobs, (seconds, res) in per_workers.items():
        error = max(abs(v / T.HIDDEN[k] - 1.0) for k, v in zip(keys, res.fitted, strict=True))
        figures["workers"][str(jobs)] = {
            "fit_s": seconds, "fits_per_s": 1.0 / seconds, "speedup": serial_s / seconds,
            "model_runs": res.evaluations, "fit_in_replays": seconds / one,
            "worst_relative_error": error, "nrmse_after": res.runs[0].nrmse_after}
    print(json.dumps(figures, indent=1))
    import summary

    for jobs, w in figures["workers"].items():
        summary.add("fit", f"4-parameter fit, 15 s record, --jobs {jobs}", w["fit_s"], "s",
                    baseline=f"one replay {one:.3f} s, serial fit {serial_s:.1f} s",
                    ratio=w["speedup"], target="< 1 min on 2 cores")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
