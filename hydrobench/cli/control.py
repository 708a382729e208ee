"""Control-analysis subcommands: tune, step-metrics, thumb-rules, bode, natural-frequency,
volume-orifice, sensitivity (fit: cli/fit.py).

Each prints a table on a terminal, one JSON document with ``--json`` (for scripts), nothing
but errors with ``--quiet``, and writes its figures as PNG with ``--plot``. Progress of long
runs goes to stderr when it is a terminal. Values are SI unless a unit is written.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError

# --- shared helpers ---------------------------------------------------------------------


def _common(p: argparse.ArgumentParser, plot: bool = True) -> None:
    if plot:
        p.add_argument("--plot", metavar="PNG", help="write the figure to this PNG file")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def _bench_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a bench value, e.g. friction.coulomb_force=0 or "
                        "valve.tau='5 ms' (plain numbers are SI)")


def _tty(args: argparse.Namespace) -> bool:
    return not args.quiet and sys.stderr.isatty()


def _status(args: argparse.Namespace) -> Callable[[str], None] | None:
    """A line writer to stderr on a terminal (None when quiet or piped)."""
    if not _tty(args):
        return None

    def write(text: str) -> None:
        sys.stderr.write(f"\r\033[K{text}")
        sys.stderr.flush()

    return write


def _counter(args: argparse.Namespace, what: str) -> Callable[[int, int], None] | None:
    status = _status(args)
    if status is None:
        return None

    def show(done: int, total: int) -> None:
        status(f"{what}: {done}/{total}")
        if done >= total:
            sys.stderr.write("\n")

    return show


def _end_status(args: argparse.Namespace) -> None:
    if _tty(args):
        sys.stderr.write("\r\033[K")
        sys.stderr.flush()


def _clean(value: Any) -> Any:
    """JSON-ready: numpy to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return _clean(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    if args.json:
        print(json.dumps(_clean(data)))
    elif not args.quiet:
        print(text)


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _table(header: list[str], rows: list[list[Any]]) -> str:
    cells = [header] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _load(args: argparse.Namespace) -> Any:
    """The scenario of ``args.scenario`` with the ``--set`` bench overrides applied."""
    from hydrobench.config.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    overrides = getattr(args, "set", None) or []
    if overrides:
        scenario = _with_overrides(scenario, overrides)
    return scenario


def _with_overrides(scenario: Any, items: list[str]) -> Any:
    from hydrobench.analysis.sensitivity import resolve_parameter, with_parameters
    from hydrobench.config.bench import BENCH
    from hydrobench.config.units import to_si

    values = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise AnalysisError(f"--set {item!r}: expected KEY=VALUE")
        key = resolve_parameter(name)
        kind = BENCH.entry(key).kind
        values[key] = to_si(text.strip(), kind) if kind != "number" else _number(text, key)
    return with_parameters(scenario, values)


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise AnalysisError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise AnalysisError(f"{what}: {text!r} is not finite")
    return value


METRIC_HEADER = ["rise s", "overshoot %", "settling s", "ss error", "IAE", "ISE", "ITAE",
                 "peak cmd V"]


def _metric_row(m: Any) -> list[Any]:
    return [m.rise_time, m.overshoot, m.settling_time, m.steady_state_error, m.iae, m.ise,
            m.itae, m.peak_command]


def scaled_steps(scenario: Any, fraction: float | None) -> Any:
    """The scenario with its setpoint steps scaled by ``fraction`` about the initial value
    (small steps keep a servo out of valve saturation); unchanged for None."""
    from hydrobench.control import stimuli as signals

    if fraction is None:
        return scenario
    stim = scenario.stimulus
    if not isinstance(stim, signals.Steps):
        raise AnalysisError("--step-fraction needs a scenario whose stimulus is steps")
    if not fraction > 0.0:
        raise AnalysisError("--step-fraction must be > 0")
    steps = [(t, stim.initial + fraction * (v - stim.initial)) for t, v in stim.steps]
    return replace(scenario, stimulus=signals.Steps(stim.initial, steps))


def _ylabel(scenario: Any) -> str:
    return {"position_servo": "position (m)", "motor_velocity_servo": "speed (rad/s)",
            "motor_position_servo": "angle (rad)"}.get(scenario.circuit, "output (SI)")


def _run_metrics(scenario: Any, gains: Any) -> tuple[Any, Any]:
    """Step metrics of the scenario's first step with ``gains``, and the recording."""
    from hydrobench.analysis.metrics import all_step_metrics
    from hydrobench.simulation.offline import run

    rec = run(replace(scenario, controller=gains), progress=False)
    y = rec["velocity"] if scenario.circuit == "motor_velocity_servo" else rec["position"]
    return all_step_metrics(rec["time"], y, rec["setpoint"], rec["command"])[0], rec


# --- tune -------------------------------------------------------------------------------


def _tuning_point(scenario: Any, start: float | None, step: float | None) -> tuple[float, float]:
    from hydrobench.analysis.tuning import servo_step

    r0, first = servo_step(scenario)
    if start is None:
        start = r0 + first if scenario.circuit == "motor_velocity_servo" else r0
    if step is None:
        step = 0.1 * first
    return float(start), float(step)


def tune(scenario: Any, method: str, rule: str, *, start: float | None = None,
         step: float | None = None, duration: float = 2.0, relay_amplitude: float = 0.2,
         hysteresis: float = 0.0, command_step: float | None = None, filter_ratio: float = 10.0,
         check_fraction: float | None = None,
         status: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run one tuning experiment on a servo scenario; the identified values, the ZN gains and
    the tuned loop's step metrics on the scenario's own setpoint (its steps scaled by
    ``check_fraction`` if given)."""
    from hydrobench.analysis import tuning as T

    if method not in T.METHODS:
        raise AnalysisError(f"method must be one of {', '.join(T.METHODS)}, got {method!r}")
    T.zn_ultimate(1.0, 1.0, rule)
    if not filter_ratio > 0.0:
        raise AnalysisError(f"the derivative filter ratio N must be > 0, got {filter_ratio:g}")
    T.servo_step(scenario)
    start, step = _tuning_point(scenario, start, step)
    bias = T.operating_command(scenario, start)
    base = scenario.controller
    period = 1.0 / scenario.rate
    out: dict[str, Any] = {"scenario": scenario.name, "method": method, "rule": rule.upper(),
                           "operating_point": start, "bias_command_v": bias}
    if method == "ultimate":
        loop = T.bench_loop(scenario, start=start, step=step, bias=bias)
        res = T.ultimate_gain(loop, period, duration, base.kp, base=base, bias=bias,
                              progress=status)
        kp, ti, td = T.zn_ultimate(res.ku, res.tu, rule)
        out.update(ku=res.ku, tu=res.tu, amplitude=res.amplitude, detection=res.detection,
                   step=step, runs=[{"kp": t.kp, "growth": t.growth, "period": t.period}
                                    for t in res.trials])
        experiment = res.response
    elif method == "relay":
        loop = T.bench_loop(scenario, start=start, step=0.0, bias=bias)
        res = T.relay_feedback(loop, duration, relay_amplitude, bias=bias, hysteresis=hysteresis)
        kp, ti, td = T.zn_ultimate(res.ku, res.tu, rule)
        out.update(ku=res.ku, tu=res.tu, amplitude=res.amplitude, detection=res.detection,
                   relay_amplitude_v=relay_amplitude, hysteresis=hysteresis)
        experiment = res.response
    else:
        if command_step is None:
            if scenario.circuit == "motor_velocity_servo":
                command_step = T.operating_command(scenario, start + step) - bias
            else:
                command_step = 1.0
        response = T.bench_open_step(scenario, bias=bias)(command_step, duration)
        rc = T.reaction_curve(response, command_step)
        kp, ti, td = T.zn_reaction(rc.a, rc.dead_time, rule)
        out.update(slope_r=rc.slope, dead_time_l=rc.dead_time, gain_k=rc.gain,
                   time_constant_t=rc.time_constant, a=rc.a, integrating=rc.integrating,
                   command_step_v=command_step,
                   detection="tangent at the steepest slope of the open-loop step response "
                             "(central differences); L where it crosses the initial value, "
                             "a = R L")
        experiment = response
    gains = T.parallel_gains(kp, ti, td, base, filter_ratio)
    metrics, rec = _run_metrics(scaled_steps(scenario, check_fraction), gains)
    out.update(kp_standard=kp, ti=ti, td=td,
               gains={"kp": gains.kp, "ki": gains.ki, "kd": gains.kd,
                      "derivative_filter": gains.derivative_filter},
               metrics=metrics.as_dict())
    out["_experiment"] = experiment
    out["_gains"] = gains
    out["_recording"] = rec
    return out


def write_tuned(scenario: Any, gains: Any, path: str | Path, note: str = "") -> Path:
    """Write ``scenario``'s YAML with the ``controller:`` section set to ``gains`` (SI), its
    bench path made relative to the new file; checked by loading it back."""
    import os

    import yaml

    from hydrobench.config.loader import load_yaml
    from hydrobench.config.scenario import load_scenario

    raw = load_yaml(scenario.file)
    out = Path(path)
    bench = Path(scenario.file).parent / raw.get("bench", "../bench.yaml")
    out.parent.mkdir(parents=True, exist_ok=True)
    target, folder = bench.resolve(), out.parent.resolve()
    shared = os.path.commonpath([target, folder])
    raw["bench"] = str(target) if shared == os.path.sep else os.path.relpath(target, folder)
    controller = dict(raw.get("controller") or {})
    controller.update(kp=float(f"{gains.kp:.6g}"), ki=float(f"{gains.ki:.6g}"),
                      kd=float(f"{gains.kd:.6g}"),
                      derivative_filter=f"{gains.derivative_filter:.6g} s")
    raw["controller"] = controller
    header = f"# Tuned by `hydrobench tune` from {scenario.file}{': ' + note if note else ''}\n"
    out.write_text(header + yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    load_scenario(out)
    return out


def cmd_tune(args: argparse.Namespace) -> int:
    """``hydrobench tune``."""
    from hydrobench.analysis import plots

    scenario = _load(args)
    result = tune(scenario, args.method, args.rule, start=args.start, step=args.step,
                  duration=args.duration, relay_amplitude=args.relay_amplitude,
                  hysteresis=args.hysteresis, command_step=args.command_step,
                  filter_ratio=args.filter_ratio, check_fraction=args.step_fraction,
                  status=_status(args))
    _end_status(args)
    gains = result.pop("_gains")
    experiment = result.pop("_experiment")
    rec = result.pop("_recording")
    if args.write:
        result["written"] = str(write_tuned(scenario, gains, args.write,
                                            f"ZN {args.rule.upper()} by {args.method}"))
    if args.plot:
        from hydrobench.analysis.tuning import Response

        y = rec["velocity"] if scenario.circuit == "motor_velocity_servo" else rec["position"]
        tuned = Response(rec["time"], rec["setpoint"], y, rec["command"])
        plots.responses([(f"{args.method} experiment", experiment)], args.plot,
                        title=f"{scenario.name}: {args.method} experiment",
                        ylabel=_ylabel(scenario))
        second = str(Path(args.plot).with_name(Path(args.plot).stem + "_tuned.png"))
        plots.responses([(f"ZN {args.rule.upper()}", tuned)], second,
                        title=f"{scenario.name}: ZN {args.rule.upper()} ({args.method}) "
                              f"kp={gains.kp:.4g} ki={gains.ki:.4g} kd={gains.kd:.4g}",
                        ylabel=_ylabel(scenario))
        result["plots"] = [args.plot, second]
    lines = [f"{scenario.name}: {args.method} method, {args.rule.upper()} rule"]
    if "ku" in result:
        lines.append(f"  Ku = {result['ku']:.5g}, Tu = {result['tu']:.5g} s "
                     f"(amplitude {result['amplitude']:.3g})")
    else:
        lines.append(f"  R = {result['slope_r']:.5g}/s per V, L = {result['dead_time_l']:.4g} s, "
                     f"K = {_fmt(result['gain_k'])}, T = {_fmt(result['time_constant_t'])} s, "
                     f"a = {result['a']:.4g}")
    lines.append(f"  detection: {result['detection']}")
    lines.append(f"  gains: kp = {gains.kp:.5g}, ki = {gains.ki:.5g}, kd = {gains.kd:.5g}, "
                 f"derivative_filter = {gains.derivative_filter:.4g} s")
    m = result["metrics"]
    lines.append(_table(METRIC_HEADER, [[m[k] for k in ("rise_time", "overshoot",
                                                        "settling_time", "steady_state_error",
                                                        "iae", "ise", "itae", "peak_command")]]))
    if args.write:
        lines.append(f"  wrote {result['written']}")
    _emit(args, result, "\n".join(lines))
    return 0


# --- step-metrics -----------------------------------------------------------------------


def cmd_step_metrics(args: argparse.Namespace) -> int:
    """``hydrobench step-metrics``."""
    from hydrobench.analysis.metrics import all_step_metrics, read_servo_bag

    run = read_servo_bag(args.bag, args.signal)
    steps = all_step_metrics(run.time, run.output, run.setpoint, run.command)
    if args.plot:
        from hydrobench.analysis import plots
        from hydrobench.analysis.tuning import Response

        plots.responses([(run.signal, Response(run.time, run.setpoint, run.output,
                                               run.command))], args.plot,
                        title=f"{Path(args.bag).name}: {run.actuator} {run.signal}",
                        ylabel=f"{run.signal} (SI)")
    data = {"bag": str(args.bag), "actuator": run.actuator, "signal": run.signal,
            "steps": [m.as_dict() for m in steps], "plot": args.plot}
    rows = [[f"{m.start:.3f}", m.initial, m.target, *_metric_row(m)] for m in steps]
    text = (f"{args.bag}: {run.actuator} {run.signal}, {len(steps)} step(s)\n"
            + _table(["step at s", "from", "to", *METRIC_HEADER], rows))
    _emit(args, data, text)
    return 0


# --- thumb rules ------------------------------------------------------------------------


THUMB_EXPECTED = {
    "Kp": "larger Kp: faster rise, more overshoot, smaller steady-state error",
    "Ti": "smaller Ti: more integral action, more overshoot, steady-state error removed faster",
    "Td": "larger Td: more damping, less overshoot and settling (until noise/limits)",
}


def thumb_rules(scenario: Any, gains: Any, factors: tuple[float, ...] = (0.5, 2.0),
                progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Step metrics of the scenario with Kp, Ti, Td of the standard form each scaled.

    In the standard form u = Kp (e + 1/Ti int e + Td de/dt): scaling Kp scales Ki and Kd
    too; Ti scales Ki by 1/factor; Td scales Kd and the derivative filter by factor.
    Variations of a term the controller lacks (no I or no D) are skipped.
    """
    from hydrobench.analysis.tuning import Response

    variants: list[tuple[str, str, float, Any]] = [("base", "-", 1.0, gains)]
    for f in factors:
        variants.append(("Kp", f"Kp x{f:g}", f, replace(gains, kp=gains.kp * f, ki=gains.ki * f,
                                                          kd=gains.kd * f)))
    if gains.ki > 0.0:
        for f in factors:
            variants.append(("Ti", f"Ti x{f:g}", f, replace(gains, ki=gains.ki / f)))
    if gains.kd > 0.0:
        for f in factors:
            variants.append(("Td", f"Td x{f:g}", f, replace(
                gains, kd=gains.kd * f, derivative_filter=gains.derivative_filter * f)))
    rows = []
    runs: dict[str, Response] = {}
    for i, (group, label, factor, g) in enumerate(variants):
        metrics, rec = _run_metrics(scenario, g)
        y = rec["velocity"] if scenario.circuit == "motor_velocity_servo" else rec["position"]
        runs[label] = Response(rec["time"], rec["setpoint"], y, rec["command"])
        rows.append({"group": group, "variant": label, "factor": factor, "kp": g.kp, "ki": g.ki,
                     "kd": g.kd, **metrics.as_dict()})
        if progress:
            progress(i + 1, len(variants))
    return {"scenario": scenario.name, "base": {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd,
                                                "derivative_filter": gains.derivative_filter},
            "rows": rows, "expected": {k: v for k, v in THUMB_EXPECTED.items()
                                       if any(r["group"] == k for r in rows)},
            "_runs": runs}


def cmd_thumb_rules(args: argparse.Namespace) -> int:
    """``hydrobench thumb-rules``."""
    from hydrobench.analysis import plots

    scenario = _load(args)
    from hydrobench.analysis.tuning import servo_step

    servo_step(scenario)
    gains = scenario.controller
    source = "scenario"
    if args.tune:
        tuned = tune(scenario, args.tune, "PID", status=_status(args))
        gains = tuned["_gains"]
        source = f"ZN PID by {args.tune}"
    result = thumb_rules(scaled_steps(scenario, args.step_fraction), gains,
                         progress=_counter(args, "runs"))
    result["step_fraction"] = args.step_fraction
    runs = result.pop("_runs")
    result["base_source"] = source
    if args.plot:
        groups: dict[str, list[tuple[str, Any]]] = {}
        for row in result["rows"]:
            if row["group"] == "base":
                continue
            groups.setdefault(row["group"], [("base", runs["-"])]).append(
                (row["variant"], runs[row["variant"]]))
        plots.thumb_rules(groups, args.plot, title=f"{scenario.name}: thumb rules "
                                                   f"(base {source})", ylabel=_ylabel(scenario))
        result["plot"] = args.plot
    rows = [[r["variant"], r["kp"], r["ki"], r["kd"], r["rise_time"], r["overshoot"],
             r["settling_time"], r["steady_state_error"], r["iae"], r["peak_command"]]
            for r in result["rows"]]
    text = (f"{scenario.name}: base gains from {source}\n"
            + _table(["variant", "kp", "ki", "kd", "rise s", "overshoot %", "settling s",
                      "ss error", "IAE", "peak cmd V"], rows)
            + "\n" + "\n".join(f"  expected: {v}" for v in result["expected"].values()))
    _emit(args, result, text)
    return 0


# --- bode -------------------------------------------------------------------------------


def _datasheet_point(text: str) -> tuple[float, float | None, float | None]:
    f_text, sep, value = text.partition(":")
    if not sep:
        raise AnalysisError("--datasheet-point must read FREQ_HZ:PHASE_DEG or FREQ_HZ:GAIN dB")
    f = _number(f_text, "datasheet frequency")
    value = value.strip()
    if value.lower().endswith("db"):
        return f, None, _number(value[:-2], "datasheet gain")
    return f, _number(value.removesuffix("deg"), "datasheet phase"), None


def bode(scenario: Any, input_signal: str, output: str, method: str, *, fmin: float,
         fmax: float, points: int, amplitude: float | None, command0: float | None,
         chirp: bool = False, progress: Callable[[int, int], None] | None = None
         ) -> dict[str, Any]:
    """Linearised and/or swept frequency responses from ``input_signal`` to ``output``."""
    from hydrobench.analysis import frequency as F
    from hydrobench.analysis import linear as LN
    from hydrobench.analysis import tuning as T

    LN.check_signal(output)
    if method not in ("linearize", "sweep", "both"):
        raise AnalysisError(f"method must be linearize, sweep or both, got {method!r}")
    if input_signal not in ("command", "setpoint"):
        raise AnalysisError(f"input must be command or setpoint, got {input_signal!r}")
    if not 0.0 < fmin < fmax or points < 2:
        raise AnalysisError("need 0 < fmin < fmax and at least 2 points")
    freqs = np.geomspace(fmin, fmax, points)
    results = []
    start = None
    if input_signal == "setpoint":
        T.servo_step(scenario)
        start, step = _tuning_point(scenario, None, None)
        bias = T.operating_command(scenario, start) if command0 is None else command0
        amp = amplitude if amplitude is not None else abs(step)
    else:
        if scenario.circuit not in ("open_loop", "motor_open_loop") and not scenario.closed_loop:
            raise AnalysisError(f"circuit {scenario.circuit} does not drive the actuator by "
                                "the valve; use an open-loop or servo scenario")
        bias = 0.0 if command0 is None else command0
        amp = 1.0 if amplitude is None else amplitude
    if method in ("linearize", "both"):
        outs = tuple(dict.fromkeys([output, "position", "velocity"]))
        model = LN.linearize(scenario.bench, bias, outputs=outs)
        if input_signal == "setpoint":
            measured = "velocity" if scenario.circuit == "motor_velocity_servo" else "position"
            model = LN.closed_loop(model, scenario.controller, 1.0 / scenario.rate, measured)
        results.append(F.FrequencyResponse(freqs, model.frequency_response(output, freqs),
                                           "linearize", input_signal, output))
    if method in ("sweep", "both"):
        if input_signal == "setpoint":
            sweep = F.setpoint_sweep(scenario, freqs, amp, start=start, bias=bias,
                                     outputs=(output,), progress=progress)[output]
        else:
            sweep = F.sine_sweep(F.bench_experiment(scenario.bench, bias), freqs, amp,
                                 offset=bias, outputs=(output,), progress=progress)[output]
        results.append(replace(sweep, input=input_signal))
        if chirp and input_signal == "command":
            ch = F.chirp_estimate(F.bench_experiment(scenario.bench, bias), fmin / 2.0,
                                  2.0 * fmax, amp, offset=bias, outputs=(output,),
                                  frequencies=freqs)[output]
            results.append(replace(ch, input=input_signal))
    return {"scenario": scenario.name, "input": input_signal, "output": output,
            "operating_command_v": bias, "amplitude": amp, "responses": results,
            "summaries": [F.bode_summary(r) for r in results]}


def cmd_bode(args: argparse.Namespace) -> int:
    """``hydrobench bode``."""
    from hydrobench.analysis import frequency as F
    from hydrobench.analysis import plots

    scenario = _load(args)
    result = bode(scenario, args.input, args.output, args.method, fmin=args.fmin,
                  fmax=args.fmax, points=args.points, amplitude=args.amplitude,
                  command0=args.operating_command, chirp=args.chirp,
                  progress=_counter(args, "frequencies"))
    responses = result.pop("responses")
    data = dict(result)
    data["responses"] = [{"source": r.source, "frequency_hz": r.frequency,
                          "gain_db": r.magnitude_db, "phase_deg": r.phase_deg}
                         for r in responses]
    if args.output == "spool":
        tau = scenario.bench["valve"]["tau"]
        data["spool_tau_configured_s"] = tau
    if args.datasheet_point:
        f, phase, gain = _datasheet_point(args.datasheet_point)
        data["tau_from_datasheet_point_s"] = F.tau_from_point(f, phase_deg=phase, gain_db=gain)
    if args.plot:
        marks = {}
        for s in result["summaries"]:
            marks[f"{s['source']} -45"] = s["f_minus45_hz"]
            marks[f"{s['source']} -90"] = s["f_minus90_hz"]
        extra = []
        if args.output == "spool" and scenario.bench["valve"]["dynamics"] == "first_order":
            extra.append(F.FrequencyResponse(responses[0].frequency, F.first_order(
                responses[0].frequency, scenario.bench["valve"]["tau"]), "analytic",
                args.input, "spool"))
        plots.bode([*responses, *extra], args.plot, marks=marks,
                   title=f"{scenario.name}: {args.input} -> {args.output}")
        data["plot"] = args.plot
    rows = [[s["source"], s["f_minus45_hz"], s["f_minus90_hz"], s["bandwidth_hz"],
             s["low_frequency_gain_db"], s["tau_from_f45_s"]] for s in result["summaries"]]
    text = (f"{scenario.name}: {args.input} -> {args.output} at {result['operating_command_v']:g}"
            f" V\n" + _table(["source", "f(-45) Hz", "f(-90) Hz", "bandwidth Hz",
                              "low-f gain dB", "tau=1/(2 pi f-45) s"], rows))
    if "tau_from_datasheet_point_s" in data:
        text += f"\n  tau through the datasheet point: {data['tau_from_datasheet_point_s']:.4g} s"
    _emit(args, data, text)
    return 0


# --- natural frequency ------------------------------------------------------------------


def natural_frequency(scenario: Any, *, frictionless: bool = True,
                      pulse: float = 1.0) -> dict[str, Any]:
    """Hydraulic w_h of the actuator: linearised model, the formulas, the nonlinear ringing."""
    from hydrobench.analysis import linear as LN
    from hydrobench.analysis.sensitivity import with_parameters

    if frictionless and scenario.actuator == "cylinder":
        scenario = with_parameters(scenario, {"friction.coulomb_force": 0.0,
                                              "friction.static_force": 0.0,
                                              "friction.viscous": 0.0})
    bench = scenario.bench
    model = LN.linearize(bench, 0.0)
    mode = LN.hydraulic_mode(model)
    formulas = LN.formula_frequencies(bench)
    ring = LN.free_oscillation(bench, pulse=pulse)
    return {"scenario": scenario.name, "actuator": scenario.actuator,
            "frictionless": frictionless and scenario.actuator == "cylinder",
            "linear_natural_frequency_rad_s": mode.natural_frequency,
            "linear_damping": mode.damping,
            "linear_damped_frequency_rad_s": mode.damped_frequency,
            "formulas_rad_s": {k: v for k, v in formulas.items() if not k.startswith("volume")},
            "volumes_m3": {k: v for k, v in formulas.items() if k.startswith("volume")},
            "nonlinear_ringing_rad_s": ring.frequency, "ringing_decay_per_period": ring.decay,
            "_ringing": ring}


def cmd_natural_frequency(args: argparse.Namespace) -> int:
    """``hydrobench natural-frequency``."""
    from hydrobench.analysis import plots

    scenario = _load(args)
    result = natural_frequency(scenario, frictionless=not args.with_friction, pulse=args.pulse)
    ring = result.pop("_ringing")
    lines = [f"{scenario.name}: hydraulic natural frequency of the {result['actuator']}"
             + (" (friction off)" if result["frictionless"] else ""),
             f"  linearised: w_n = {result['linear_natural_frequency_rad_s']:.5g} rad/s, "
             f"zeta = {result['linear_damping']:.3g}, w_d = "
             f"{result['linear_damped_frequency_rad_s']:.5g} rad/s"]
    for k, v in result["formulas_rad_s"].items():
        lines.append(f"  formula {k}: {v:.5g} rad/s")
    lines.append(f"  nonlinear ringing after a {args.pulse:g} V pulse: "
                 f"{result['nonlinear_ringing_rad_s']:.5g} rad/s")
    if args.plot:
        plots.ringing(ring.time, ring.signal, args.plot, title=f"{scenario.name}: free "
                      "oscillation after a valve pulse", text="\n".join(lines[1:]))
        result["plot"] = args.plot
    _emit(args, result, "\n".join(lines))
    return 0


# --- volume-orifice ---------------------------------------------------------------------


def cmd_volume_orifice(args: argparse.Namespace) -> int:
    """``hydrobench volume-orifice``: the slides' first-order exercise."""
    from hydrobench.analysis import frequency as F
    from hydrobench.analysis import linear as LN
    from hydrobench.analysis import plots

    info = LN.volume_orifice(args.volume, args.bulk_modulus, args.resistance)
    tau, gain = info["tau"], info["gain"]
    t = np.linspace(0.0, 6.0 * tau, 301)
    q = args.flow
    numeric = LN.volume_orifice_step(args.volume, args.bulk_modulus, args.resistance, q, t)
    analytic = gain * q * (1.0 - np.exp(-t / tau))
    t63 = float(np.interp(1.0 - math.exp(-1.0), numeric / numeric[-1] * (1.0 - math.exp(-6.0)),
                          t))
    w = np.geomspace(0.01 / tau, 100.0 / tau, 200)
    fr = F.FrequencyResponse(w / (2.0 * math.pi), F.first_order(w / (2.0 * math.pi), tau, gain),
                             "analytic", "flow", "pressure")
    asym = np.where(w < 1.0 / tau, 20.0 * np.log10(gain), 20.0 * np.log10(gain / (w * tau)))
    data = {**info, "transfer_function": f"p/q = {gain:.4g}/({tau:.4g} s + 1)",
            "step_flow_m3_s": q, "final_pressure_pa": gain * q,
            "time_to_63_percent_numeric_s": t63,
            "asymptote_slope_db_per_decade": -20.0}
    if args.plot:
        plots.volume_orifice(t, numeric, analytic, tau, fr, (w, asym), args.plot)
        data["plot"] = args.plot
    text = (f"volume-orifice: V = {args.volume:g} m^3, Kf = {args.bulk_modulus:g} Pa, "
            f"R = {args.resistance:g} Pa s/m^3\n"
            f"  C = V/Kf = {info['capacitance']:.4g} m^3/Pa, tau = R C = {tau:.4g} s "
            f"(corner {info['corner_rad_s']:.4g} rad/s = {info['corner_hz']:.4g} Hz)\n"
            f"  {data['transfer_function']}; step of {q:g} m^3/s -> {gain * q:.4g} Pa; "
            f"63.2 % reached at {t63:.4g} s (numeric); -20 dB/decade above the corner")
    _emit(args, data, text)
    return 0


# --- sensitivity ------------------------------------------------------------------------


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """``hydrobench sensitivity``."""
    from hydrobench.analysis import plots
    from hydrobench.analysis import sensitivity as S

    scenario = _load(args)
    keys = S.parse_parameters(args.params)
    spec = S.MetricSpec.parse(args.metric)
    nominal = np.array([S.get_parameter(scenario.bench, k) for k in keys])
    if np.any(nominal == 0.0):
        zero = [k for k, v in zip(keys, nominal, strict=True) if v == 0.0]
        raise AnalysisError(f"parameters at 0 have no relative change: {', '.join(zero)}")
    model = S.scenario_model(scenario, keys, spec)
    oat = S.one_at_a_time(model, keys, nominal, delta=args.delta,
                          progress=_counter(args, "one-at-a-time runs"))
    glob = None
    if args.method == "morris":
        glob = S.morris(model, keys, nominal, spread=args.range, trajectories=args.trajectories,
                        progress=_counter(args, "Morris runs"))
    elif args.method == "sobol":
        glob = S.sobol(model, keys, nominal, spread=args.range, samples=args.samples,
                       progress=_counter(args, "Sobol runs"))
    data: dict[str, Any] = {
        "scenario": scenario.name, "metric": str(spec), "nominal_metric": oat.metric_nominal,
        "delta": args.delta, "parameters": [
            {"key": k, "value": float(v), "elasticity": float(e), "per_unit_log": float(d),
             "low": float(lo), "high": float(hi)}
            for k, v, e, d, lo, hi in zip(keys, nominal, oat.elasticity, oat.log_derivative,
                                          oat.low, oat.high, strict=True)]}
    order = np.argsort(-np.abs(oat.log_derivative))
    data["ranking_oat"] = [keys[i] for i in order]
    if glob is not None:
        data["global"] = {"method": glob.method, "backend": glob.backend, "runs": glob.runs,
                          "range": args.range, "ranking": glob.ranking(),
                          "measures": {k: v.tolist() for k, v in glob.measures.items()}}
    if args.plot:
        gkey = None if glob is None else ("mu_star" if glob.method == "morris" else "ST")
        plots.tornado(keys, oat.low, oat.high, oat.metric_nominal, args.plot, metric=str(spec),
                      delta=args.delta, global_names=keys if glob else None,
                      global_values=None if glob is None else glob.measures[gkey],
                      global_errors=None if glob is None else glob.measures.get(
                          "mu_star_conf" if gkey == "mu_star" else "ST_conf"),
                      global_label="" if glob is None else f"{glob.method} {gkey} "
                                                           f"(+-{100 * args.range:g} %)")
        data["plot"] = args.plot
    rows = []
    for i in order:
        row = [keys[i], nominal[i], oat.elasticity[i], oat.log_derivative[i]]
        if glob is not None:
            row += [glob.measures[k][i] for k in (("mu_star", "sigma") if glob.method == "morris"
                                                  else ("S1", "ST"))]
        rows.append(row)
    header = ["parameter", "value", "elasticity", "dM/dlnp"]
    if glob is not None:
        header += ["mu*", "sigma"] if glob.method == "morris" else ["S1", "ST"]
    text = (f"{scenario.name}: {spec} = {oat.metric_nominal:.5g} at the nominal point\n"
            + _table(header, rows))
    if glob is not None:
        text += (f"\n  {glob.method} ({glob.backend}, {glob.runs} runs, +-{100 * args.range:g} "
                 f"%): {' > '.join(glob.ranking())}")
    _emit(args, data, text)
    return 0


# --- registration -----------------------------------------------------------------------


def register(sub: argparse._SubParsersAction) -> None:
    """Add the control-analysis subcommands to the ``hydrobench`` parser."""
    p = sub.add_parser("tune", help="Ziegler-Nichols tuning of a servo scenario")
    p.add_argument("scenario", help="servo scenario YAML")
    p.add_argument("--method", choices=("ultimate", "step", "relay"), default="ultimate")
    p.add_argument("--rule", choices=("P", "PI", "PID", "p", "pi", "pid"), default="PID")
    p.add_argument("--write", metavar="YAML", help="write the scenario with the tuned gains")
    p.add_argument("--start", type=float, help="operating setpoint, SI (default: initial "
                   "setpoint; a velocity servo's first target)")
    p.add_argument("--step", type=float, help="setpoint step of the experiment, SI "
                   "(default: 10 %% of the scenario's first step)")
    p.add_argument("--duration", type=float, default=2.0, help="s per experiment run")
    p.add_argument("--relay-amplitude", type=float, default=0.2, help="relay d, V")
    p.add_argument("--hysteresis", type=float, default=0.0, help="relay hysteresis, SI")
    p.add_argument("--command-step", type=float, help="open-loop step of the step method, V")
    p.add_argument("--filter-ratio", type=float, default=10.0, help="N of Tf = Td/N")
    p.add_argument("--step-fraction", type=float, help="check the tuned loop on the "
                   "scenario's setpoint steps scaled by this factor")
    _bench_options(p)
    _common(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("step-metrics", help="step-response metrics of a servo run's bag")
    p.add_argument("bag", help="rosbag2 directory")
    p.add_argument("--signal", choices=("auto", "position", "velocity"), default="auto")
    _common(p)
    p.set_defaults(func=cmd_step_metrics)

    p = sub.add_parser("thumb-rules", help="effect of Kp, Ti, Td x0.5 and x2 on a servo")
    p.add_argument("scenario", help="servo scenario YAML")
    p.add_argument("--tune", choices=("ultimate", "relay", "step"),
                   help="start from the ZN PID of this method instead of the scenario's gains")
    p.add_argument("--step-fraction", type=float, help="scale the scenario's setpoint steps "
                   "(e.g. 0.1: small steps, out of valve saturation)")
    _bench_options(p)
    _common(p)
    p.set_defaults(func=cmd_thumb_rules)

    p = sub.add_parser("bode", help="frequency response: linearised and/or swept")
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument("--input", choices=("command", "setpoint"), default="command")
    p.add_argument("--output", default="spool", help="spool, position, velocity, p_a, p_b, "
                   "p_load, q_a, q_b, effort ...")
    p.add_argument("--method", choices=("linearize", "sweep", "both"), default="both")
    p.add_argument("--chirp", action="store_true", help="add a chirp estimate to the sweep")
    p.add_argument("--fmin", type=float, default=1.0, help="Hz")
    p.add_argument("--fmax", type=float, default=200.0, help="Hz")
    p.add_argument("--points", type=int, default=20)
    p.add_argument("--amplitude", type=float, help="sine amplitude (V, or setpoint SI)")
    p.add_argument("--operating-command", type=float, help="valve command of the operating "
                   "point, V")
    p.add_argument("--datasheet-point", metavar="F:PHASE|F:GAINdB",
                   help="fit tau through a datasheet Bode point, e.g. 100:-60 or 100:-3dB")
    _bench_options(p)
    _common(p)
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser("natural-frequency", help="hydraulic natural frequency and damping")
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument("--with-friction", action="store_true", help="keep the seal friction")
    p.add_argument("--pulse", type=float, default=1.0, help="valve pulse that rings it, V")
    _bench_options(p)
    _common(p)
    p.set_defaults(func=cmd_natural_frequency)

    p = sub.add_parser("volume-orifice", help="the slides' first-order volume-orifice system")
    p.add_argument("--volume", type=float, default=2e-3, help="m^3")
    p.add_argument("--bulk-modulus", type=float, default=1.6e9, help="Pa")
    p.add_argument("--resistance", type=float, default=1e9, help="Pa s/m^3")
    p.add_argument("--flow", type=float, default=1e-4, help="flow step, m^3/s")
    _common(p)
    p.set_defaults(func=cmd_volume_orifice)

    p = sub.add_parser("sensitivity", help="parameter sensitivity of a run's metric")
    p.add_argument("scenario", help="scenario YAML")
    p.add_argument("--params", required=True, help="comma-separated bench keys, e.g. "
                   "bulk_modulus,valve.tau,friction.FC")
    p.add_argument("--metric", required=True, help="signal:metric, e.g. position:overshoot")
    p.add_argument("--delta", type=float, default=0.05, help="one-at-a-time relative step")
    p.add_argument("--method", choices=("morris", "sobol", "none"), default="morris",
                   help="global measure")
    p.add_argument("--range", type=float, default=0.2, help="global sampling +- fraction")
    p.add_argument("--trajectories", type=int, default=10, help="Morris trajectories")
    p.add_argument("--samples", type=int, default=64, help="Sobol base samples (power of 2)")
    _bench_options(p)
    _common(p)
    p.set_defaults(func=cmd_sensitivity)
