"""Servo design studies on a scenario: Ziegler-Nichols tuning, the thumb rules of Kp, Ti
and Td, Bode responses, the hydraulic natural frequency, and ``--set`` bench settings.

Each study returns plain data (SI, keys with units in their names) for the CLI to print
and for notebooks; the CLI only parses, calls one of these and prints. Tuning rules and
experiments are in :mod:`hydrobench.analysis.tuning`, frequency responses in
:mod:`hydrobench.analysis.frequency`, the linear model in :mod:`hydrobench.analysis.linear`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from hydrobench.analysis import AnalysisError


def with_settings(scenario: Any, items: list[str]) -> Any:
    """``scenario`` with ``KEY=VALUE`` bench settings applied (``--set``; plain numbers SI)."""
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
        values[key] = to_si(text.strip(), kind) if kind != "number" else parse_number(text, key)
    return with_parameters(scenario, values)



def parse_number(text: str, what: str) -> float:
    """``text`` as a finite float; AnalysisError naming ``what`` otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise AnalysisError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise AnalysisError(f"{what}: {text!r} is not finite")
    return value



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



def output_label(scenario: Any) -> str:
    """Axis label of the variable a servo scenario controls."""
    return {"position_servo": "position (m)", "motor_velocity_servo": "speed (rad/s)",
            "motor_position_servo": "angle (rad)"}.get(scenario.circuit, "output (SI)")



def run_metrics(scenario: Any, gains: Any) -> tuple[Any, Any]:
    """Step metrics of the scenario's first step with ``gains``, and the recording."""
    from hydrobench.analysis.metrics import all_step_metrics
    from hydrobench.simulation.offline import run

    rec = run(replace(scenario, controller=gains), progress=False)
    y = rec["velocity"] if scenario.circuit == "motor_velocity_servo" else rec["position"]
    return all_step_metrics(rec["time"], y, rec["setpoint"], rec["command"])[0], rec



def tuning_point(scenario: Any, start: float | None, step: float | None) -> tuple[float, float]:
    """Operating setpoint and experiment step (SI) of a servo, defaulted from its steps."""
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
    start, step = tuning_point(scenario, start, step)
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
    metrics, rec = run_metrics(scaled_steps(scenario, check_fraction), gains)
    out.update(kp_standard=kp, ti=ti, td=td,
               gains={"kp": gains.kp, "ki": gains.ki, "kd": gains.kd,
                      "derivative_filter": gains.derivative_filter},
               metrics=metrics.as_dict())
    out["_experiment"] = experiment
    out["_gains"] = gains
    out["_recording"] = rec
    return out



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
        metrics, rec = run_metrics(scenario, g)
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
        start, step = tuning_point(scenario, None, None)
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


def volume_orifice_study(volume: float, bulk_modulus: float, resistance: float,
                         flow: float) -> dict[str, Any]:
    """The slides' volume-orifice exercise: tau = R V / Kf (s), the step response to a flow
    step ``flow`` (m^3/s) integrated numerically next to the closed form, the 63.2 % time and
    the Bode magnitude with its asymptotes. ``_curves`` holds the arrays for the figure."""
    from hydrobench.analysis import frequency as F
    from hydrobench.analysis import linear as LN

    info = LN.volume_orifice(volume, bulk_modulus, resistance)
    tau, gain = info["tau"], info["gain"]
    t = np.linspace(0.0, 6.0 * tau, 301)
    numeric = LN.volume_orifice_step(volume, bulk_modulus, resistance, flow, t)
    analytic = gain * flow * (1.0 - np.exp(-t / tau))
    t63 = float(np.interp(1.0 - math.exp(-1.0), numeric / numeric[-1] * (1.0 - math.exp(-6.0)),
                          t))
    w = np.geomspace(0.01 / tau, 100.0 / tau, 200)
    fr = F.FrequencyResponse(w / (2.0 * math.pi), F.first_order(w / (2.0 * math.pi), tau, gain),
                             "analytic", "flow", "pressure")
    asym = np.where(w < 1.0 / tau, 20.0 * np.log10(gain), 20.0 * np.log10(gain / (w * tau)))
    return {**info, "transfer_function": f"p/q = {gain:.4g}/({tau:.4g} s + 1)",
            "step_flow_m3_s": flow, "final_pressure_pa": gain * flow,
            "time_to_63_percent_numeric_s": t63, "asymptote_slope_db_per_decade": -20.0,
            "_curves": (t, numeric, analytic, tau, fr, (w, asym))}


def sensitivity_study(scenario: Any, params: str, metric: str, *, delta: float, method: str,
                      spread: float, trajectories: int, samples: int,
                      progress: Callable[[str], Callable[[int, int], None] | None],
                      workers: Any = None
                      ) -> tuple[dict[str, Any], list[str], np.ndarray, Any, Any]:
    """One-at-a-time and (Morris or Sobol, or ``method='none'``) global sensitivity of a
    run's ``metric`` ('signal:name') to the comma-separated bench ``params``.

    Returns the JSON-ready summary, the dotted keys, their nominal SI values, the
    one-at-a-time result and the global result (None for 'none'). ``progress(what)`` gives
    a ``(done, total)`` callback per phase, or None. ``workers``
    (:class:`~hydrobench.analysis.parallel.Workers`) spreads the runs over processes or a
    Dask cluster; the result is the same as in one process.
    """
    from hydrobench.analysis import sensitivity as S

    keys = S.parse_parameters(params)
    spec = S.MetricSpec.parse(metric)
    nominal = np.array([S.get_parameter(scenario.bench, k) for k in keys])
    if np.any(nominal == 0.0):
        zero = [k for k, v in zip(keys, nominal, strict=True) if v == 0.0]
        raise AnalysisError(f"parameters at 0 have no relative change: {', '.join(zero)}")
    model = S.scenario_model(scenario, keys, spec)
    oat = S.one_at_a_time(model, keys, nominal, delta=delta,
                          progress=progress("one-at-a-time runs"), workers=workers)
    glob = None
    if method == "morris":
        glob = S.morris(model, keys, nominal, spread=spread, trajectories=trajectories,
                        progress=progress("Morris runs"), workers=workers)
    elif method == "sobol":
        glob = S.sobol(model, keys, nominal, spread=spread, samples=samples,
                       progress=progress("Sobol runs"), workers=workers)
    data: dict[str, Any] = {
        "scenario": scenario.name, "metric": str(spec), "nominal_metric": oat.metric_nominal,
        "delta": delta, "parameters": [
            {"key": k, "value": float(v), "elasticity": float(e), "per_unit_log": float(d),
             "low": float(lo), "high": float(hi)}
            for k, v, e, d, lo, hi in zip(keys, nominal, oat.elasticity, oat.log_derivative,
                                          oat.low, oat.high, strict=True)]}
    order = np.argsort(-np.abs(oat.log_derivative))
    data["ranking_oat"] = [keys[i] for i in order]
    if glob is not None:
        data["global"] = {"method": glob.method, "backend": glob.backend, "runs": glob.runs,
                          "workers": getattr(workers, "label", "serial"),
                          "range": spread, "ranking": glob.ranking(),
                          "measures": {k: v.tolist() for k, v in glob.measures.items()}}
    return data, keys, nominal, oat, glob
