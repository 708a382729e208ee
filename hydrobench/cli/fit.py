"""``hydrobench fit`` and ``hydrobench calibrate``: bench parameters fitted to measured runs.

``fit`` prints the parameter table (start, fitted, std in datasheet units, correlations
and warnings) and the NRMSE per record and signal before and after, the fit records' and
the ``--validate`` records' (replayed after the fit, never fitted to) side by side; a JSON
document with ``--json``; ``--write`` writes the fitted bench file,
``--report DIR`` the calibration report. ``calibrate`` is ``fit`` that writes the report
(and the fitted bench into it). ``--jobs N`` / ``--dask ADDRESS`` run the records and the
Jacobian's columns at once (analysis.parallel); the result is the serial one.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from hydrobench.cli.control import _worker_options, _workers
from hydrobench.model.errors import refuse_existing


def _load(args: argparse.Namespace, path: str | None = None) -> Any:
    """The scenario (``path`` or the command's) with the ``--set KEY=VALUE`` overrides
    (plain numbers SI) applied."""
    from hydrobench.analysis.design import with_settings
    from hydrobench.config.scenario import load_scenario

    return with_settings(load_scenario(path or args.scenario), args.set or [])


def _shown(key: str, value: float) -> str:
    from hydrobench.config.parameters import quantity_text

    return quantity_text(key, value) if math.isfinite(value) else "n/a"


def fit_comments(result: Any, records: list[str]) -> tuple[str, dict[str, str]]:
    """(file header, {key: end-of-line comment}) saying what was fitted to which records
    and how it predicts the validation records."""
    names = ", ".join(Path(r).name for r in records)
    checked = ", ".join(Path(r.name).name for r in result.validation)
    lines = [f"Bench fitted by `hydrobench fit` to {names}"
             + (f"; validated on {checked} (not fitted to)" if checked else ""),
             f"signals {', '.join(result.signals)}; loss {result.loss}"
             + (f"; window {result.window[0]:g}..{result.window[1]:g} s" if result.window
                else "") + f"; {result.evaluations} model runs",
             "fitted: " + ", ".join(result.keys)]
    lines += [f"NRMSE {Path(r.name).name}: " + ", ".join(
        f"{s} {100 * r.nrmse_before[s]:.2f} -> {100 * r.nrmse_after[s]:.2f} %"
        for s in result.signals) for r in result.runs]
    lines += [f"validation NRMSE {Path(r.name).name}: " + ", ".join(
        f"{s} {100 * r.nrmse_before[s]:.2f} -> {100 * r.nrmse_after[s]:.2f} %"
        for s in result.signals) for r in result.validation]
    lines += [f"warning: {w}" for w in result.warnings]
    comments = {k: f"fitted to {names}: +- {_shown(k, s)} (start {_shown(k, a)})"
                for k, a, s in zip(result.keys, result.initial, result.std, strict=True)}
    return "\n".join(lines), comments


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows, strict=True)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    return "\n".join("  " + fmt.format(*map(str, row)) for row in [header, *rows])


def cmd_fit(args: argparse.Namespace) -> int:
    """``hydrobench fit`` / ``calibrate``."""
    from dataclasses import replace

    from hydrobench.analysis import fit as FT
    from hydrobench.analysis.sensitivity import parse_parameters

    scenario = _load(args)
    keys = parse_parameters(args.params)

    def read(items: list[str]) -> list[Any]:
        """The records of RECORD or RECORD@SCENARIO.yaml items."""
        records = []
        for item in items:
            path, at, under = item.rpartition("@")
            if not at or not under.endswith((".yaml", ".yml")):
                path, under = item, ""
            record = FT.read_measurement(path, scenario.actuator, args.map)
            records.append(replace(record, scenario=_load(args, under)) if under else record)
        return records

    records, checks = read(args.to), read(args.validate)
    report = getattr(args, "report", None)
    write = args.write or (str(Path(report) / "fitted_bench.yaml") if report else None)
    for target in (report, args.write):  # refused before the fit, not after its minutes
        if target:
            refuse_existing(target, args.overwrite)
    signals = tuple(s.strip() for s in args.signals.split(",")) if args.signals else None
    tty = not args.quiet and sys.stderr.isatty()

    def progress(n: int) -> None:
        sys.stderr.write(f"\r\033[Kmodel runs: {n}")
        sys.stderr.flush()

    result = FT.fit(scenario, records, keys, signals=signals,
                    bounds=FT.parse_bounds(args.bounds, keys),
                    window=FT.parse_window(args.window), loss=args.loss,
                    f_scale=args.f_scale, method=args.method,
                    max_evaluations=args.max_evaluations, progress=progress if tty else None,
                    workers=_workers(args), validate=checks,
                    input_spool=args.input_spool, jacobian=args.jacobian)
    if tty:
        sys.stderr.write("\r\033[K")
    data = {"scenario": scenario.name, "measurements": [r.name for r in records],
            "validation_records": [r.name for r in checks], **result.as_dict()}
    header, comments = fit_comments(result, [r.name for r in records])
    if write:
        from hydrobench.config.writer import write_scenario_bench

        data["written"] = str(write_scenario_bench(scenario.file, write, result.values,
                                                   header=header, comments=comments,
                                                   overwrite=args.overwrite))
    if report:
        from hydrobench.analysis.calibration import write_report

        data["report"] = str(write_report(result, scenario, report,
                                          bench_file=data.get("written"),
                                          overwrite=args.overwrite))
    if args.plot:
        from hydrobench.analysis import plots

        plots.fit_comparison(records[0].time, records[0].signals, result.before, result.after,
                             result.signals, args.plot,
                             p_atm=scenario.bench["fluid"]["atmospheric_pressure"],
                             title=f"{scenario.name} fitted to {Path(records[0].name).name}")
        data["plot"] = args.plot
    if args.quiet:
        return 0
    if args.json:
        print(json.dumps(data))
        return 0
    rows = [[k, _shown(k, a), _shown(k, b), _shown(k, s),
             f"{100 * s / abs(b):.3g}" if b else "n/a"]
            for k, a, b, s in zip(keys, result.initial, result.fitted, result.std, strict=True)]
    nrmse = [[Path(r.name).name, s, f"{100 * r.nrmse_before[s]:.3g}",
              f"{100 * r.nrmse_after[s]:.3g}", role]
             for role, runs in (("fit", result.runs), ("validation", result.validation))
             for r in runs for s in result.signals]
    text = (f"{scenario.name} fitted to {len(records)} record(s)"
            + (f", validated on {len(checks)}" if checks else "")
            + f" ({result.evaluations} model runs, {result.seconds:.1f} s, {result.message})\n"
            + _table(["parameter", "start", "fitted", "std", "std %"], rows) + "\n"
            + _table(["record", "signal", "NRMSE % before", "after", "set"], nrmse))
    text += "".join(f"\n  warning: {w}" for w in result.warnings)
    for what in ("written", "report", "plot"):
        if what in data:
            text += f"\n  wrote {data[what]}"
    print(text)
    return 0


def _arguments(p: argparse.ArgumentParser, *, report_required: bool) -> None:
    p.add_argument("scenario", help="scenario YAML of the measured bench")
    p.add_argument("--to", required=True, action="append", metavar="RECORD",
                   help="measured bag (or CSV/.mat with --map), RECORD@SCENARIO.yaml when "
                        "taken under another scenario of the bench (e.g. other held port "
                        "pressures); repeat to fit several records to one parameter set")
    p.add_argument("--validate", action="append", default=[], metavar="RECORD",
                   help="a record not fitted to (as --to, RECORD@SCENARIO.yaml too): after "
                        "the fit it is run with the start and the fitted values and its "
                        "NRMSE reported beside the fit records'; repeatable")
    p.add_argument("--map", help="mapping of the CSV/.mat records")
    p.add_argument("--params", required=True,
                   help="comma-separated dotted keys, e.g. valve.nominal_flow,"
                        "lines.a.counterbalance.setting,valve.edges.pa.k_zero")
    p.add_argument("--bounds", help="key=low:high,... in datasheet units or SI, e.g. "
                   "'lines.a.counterbalance.setting=80bar:200bar' (default: the key's documented "
                   "range, hydrobench.config.ranges, else 0.1x to 10x)")
    p.add_argument("--signals", help="comma-separated recorded signals: pressures p_a,p_b,"
                   "p_port_a,p_port_b,p_pilot_a,p_pilot_b,p_supply, position,velocity,"
                   "effort,spool, flows q_a,q_b,q_supply,q_tank (default: p_a,p_b,position; "
                   "a motor's p_a,p_b,velocity; a valve test's flows)")
    p.add_argument("--window", metavar="T0:T1", help="fit over this time window of each "
                   "record, s from its first command")
    p.add_argument("--loss", choices=("linear", "soft_l1", "huber", "cauchy"),
                   default="linear", help="robust losses weigh outliers down")
    p.add_argument("--f-scale", type=float, default=3.0,
                   help="residual (in noise levels) where a robust loss starts to bend")
    p.add_argument("--method", choices=("adaptive", "fixed"), default="adaptive",
                   help="integrator of the model runs")
    p.add_argument("--jacobian", choices=("batched", "central"), default="batched",
                   help="batched: the perturbed runs on common steps in one compiled call "
                        "per record (rtol 1e-6); central: 2 p whole runs (rtol 1e-7), the "
                        "first method; the residuals at rtol 1e-7 with either")
    p.add_argument("--input-spool", action="store_true",
                   help="drive the hydraulics by each record's measured spool position "
                        "(mapped back through valve.spool_sensor) instead of its command: "
                        "calibrate the hydraulics apart from the valve")
    p.add_argument("--max-evaluations", type=int, default=200, help="model runs at most")
    _worker_options(p)
    p.add_argument("--write", metavar="YAML", help="write the fitted bench file")
    p.add_argument("--report", metavar="DIR", required=report_required,
                   help="write the calibration report (Markdown and plots) here")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --write file or --report directory")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a bench value first, e.g. valve.tau='5 ms' (plain numbers "
                        "are SI)")
    p.add_argument("--plot", metavar="PNG", help="write the first record's figure")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=cmd_fit)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``fit`` and ``calibrate`` to the ``hydrobench`` parser."""
    _arguments(sub.add_parser("fit", help="least-squares fit of bench parameters to "
                                          "measured records"), report_required=False)
    _arguments(sub.add_parser("calibrate", help="fit and write the calibration report "
                                                "(Markdown, plots, fitted bench)"),
               report_required=True)
