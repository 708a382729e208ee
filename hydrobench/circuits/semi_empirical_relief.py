"""Test system of the semi-empirical relief valve (chapter Eq. 2.61, 2.131-2.135).

A flow source (the input) fills the volume V in front of the valve whose orifice
coefficient K follows Eq. 2.134::

    p1'       = Be / V (q_in - K sqrt(p1))                 (2.61 with 2.131)
    Cdyna K'  = p1 - pref - (C1 + C2 p1) K                 (2.134)

States: p1 (gauge Pa), K (m^3/(s Pa^0.5)). Boundaries: p1 >= 0, 0 <= K <= K_max.
C1 and C2 come from the file's measured points (:func:`semi_empirical.identify_static`,
the chapter's example). :func:`identify_from_model` runs the whole method of section
2.16.5 on the physical spool valve of :mod:`relief_valve`: two points of its static
curve give C1 and C2, its step response gives Cdyna.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hydrobench.circuits import relief_valve
from hydrobench.circuits.base import Circuit, Result, input_table
from hydrobench.model._jit import kernel
from hydrobench.model.components import semi_empirical as se
from hydrobench.model.components import spec as S
from hydrobench.model.volume import pressure_rate_bounded

BE = 0
VOLUME = 1
PREF = 2
C1 = 3
C2 = 4
CDYNA = 5
K_MAX = 6
N_PARAMS = 7

STATES = ("p1", "k")
OUTPUTS = ("q1", "q_in")

SPEC = {
    "valve": se.RELIEF_SPEC,
    "test_circuit": {
        "bulk_modulus": S.BULK_MODULUS, "volume": S.VOLUME, "initial_flow": S.FLOW_OR_ZERO,
        "step_flow": S.FLOW_OR_ZERO, "step_time": S.INSTANT_MS, "duration": S.DURATION_MS,
    },
}


def with_static(values: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The SI ``values`` of the file with C1 and C2 identified from its points (Eq. 2.135)."""
    valve = dict(values["valve"])
    valve["c1"], valve["c2"] = se.identify_static(valve["points"], valve["reference_pressure"])
    return {**values, "valve": valve}


@kernel
def rhs(t, y, p, tt, uu, dy, out) -> None:
    """dy/dt of the test system (Eq. 2.61, 2.131, 2.134)."""
    p1 = max(y[0], 0.0)
    k = min(max(y[1], 0.0), p[K_MAX])
    q1 = se.relief_flow(k, p1)
    q_in = np.interp(t, tt, uu[0])
    dy[0] = pressure_rate_bounded(p[BE], p[VOLUME], q_in - q1, 0.0, y[0], 0.0)
    dy[1] = se.relief_k_rate(y[1], p1, p[PREF], p[C1], p[C2], p[CDYNA], p[K_MAX])
    out[0], out[1] = q1, q_in


@kernel
def project(y, p) -> None:
    """The boundaries p1 >= 0 and 0 <= K <= K_max after a step."""
    y[0] = max(y[0], 0.0)
    y[1] = min(max(y[1], 0.0), p[K_MAX])


def build(values: dict[str, dict[str, Any]],
          inputs: tuple[np.ndarray, np.ndarray] | None = None, *, bulk_modulus: float | None = None,
          volume: float | None = None, y0: np.ndarray | None = None) -> Circuit:
    """The circuit from :func:`with_static` values; default inputs: the file's flow step,
    from the settled initial flow."""
    valve, rig = values["valve"], values["test_circuit"]
    p = np.zeros(N_PARAMS)
    p[BE] = rig["bulk_modulus"] if bulk_modulus is None else bulk_modulus
    p[VOLUME] = rig["volume"] if volume is None else volume
    p[PREF], p[C1], p[C2] = valve["reference_pressure"], valve["c1"], valve["c2"]
    p[CDYNA], p[K_MAX] = valve["cdyna"], valve["max_k"]
    if inputs is None:
        q0, q1, ts = rig["initial_flow"], rig["step_flow"], rig["step_time"]
        inputs = input_table([(0.0, [q0]), (ts, [q0]), (ts, [q1]), (rig["duration"], [q1])])
    if y0 is None:
        y0 = steady_state(float(inputs[1][0, 0]), p)
    return Circuit("semi_empirical_relief", rhs, project, p, inputs[0], inputs[1],
                   np.asarray(y0, dtype=np.float64), np.array([1e5, 1e-9]), STATES, OUTPUTS,
                   {"p1": (0.0, np.inf), "k": (0.0, valve["max_k"])})


def steady_state(flow: float, p: np.ndarray) -> np.ndarray:
    """(p1, K) at which the valve passes ``flow`` m^3/s in steady state (Eq. 2.135)."""
    from scipy.optimize import brentq

    if flow <= 0.0:
        return np.array([0.0, 0.0])
    limit = min(se.valid_pressure_limit(p[C1], p[C2]), 1e9)
    p1 = brentq(lambda q: se.static_flow(q, p[PREF], p[C1], p[C2]) - flow, p[PREF] * (1 + 1e-12),
                limit * (1 - 1e-9))
    return np.array([p1, flow / np.sqrt(p1)])


def step_response(values: dict[str, dict[str, Any]], realtime: bool = False) -> Result:
    """p1 and K after the file's flow step (``values`` of :func:`with_static`)."""
    circuit = build(values)
    duration = values["test_circuit"]["duration"]
    return circuit.realtime(duration) if realtime else circuit.offline(duration, 1001)


def identify_from_model(spool: dict[str, dict[str, Any]], values: dict[str, dict[str, Any]],
                        flows: tuple[float, float] = (10 / 60000, 40 / 60000)) -> dict[str, Any]:
    """The chapter's identification (section 2.16.5) run on the physical spool valve.

    Two steady points of its static curve (each flow held until the valve settles) give
    C1 and C2 (Eq. 2.135) at its cracking pressure; its flow-step response gives Cdyna
    (Eq. 2.134) by least squares. Returns the identified values, the "measurements" and
    the fitted response. ``spool`` holds the SI values of the spool valve's file,
    ``values`` those of this circuit's (with_static).
    """
    pref = spool["valve"]["setting"]
    rig = spool["test_circuit"]
    points = []
    for flow in flows:
        held = relief_valve.build(relief_valve.SPOOL, spool,
                                  input_table([(0.0, [flow]), (1.0, [flow])]))
        points.append((float(held.offline(1.0, 2)["p1"][-1]), flow))
    c1, c2 = se.identify_static(points, pref)
    step = relief_valve.step_response(relief_valve.SPOOL, spool)
    times, measured = step.t, step["p1"]
    values = {**values, "valve": {**values["valve"], "reference_pressure": pref, "c1": c1,
                                  "c2": c2}}
    reference = relief_valve.build(relief_valve.SPOOL, spool)
    inputs = (reference.tt, reference.uu)

    def simulate(cdyna: float) -> np.ndarray:
        values["valve"]["cdyna"] = cdyna
        circuit = build(values, inputs, bulk_modulus=rig["bulk_modulus"], volume=rig["volume"],
                        y0=np.zeros(2))
        return circuit.offline(float(times[-1]), len(times))["p1"]

    guess = 0.005 * (c1 + c2 * pref)
    cdyna, rms = se.fit_cdyna(times, measured, simulate, guess)
    return {"pref": pref, "points": points, "c1": c1, "c2": c2, "cdyna": cdyna, "rms": rms,
            "times": times, "measured": measured, "fitted": simulate(cdyna)}
