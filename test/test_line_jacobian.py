"""The closed-form Jacobian of benches with counterbalance valves, damped pilots and a load
table against central differences of bench_rhs, at the states of real runs.

The states are the plant's after each 10 ms tick of the crane of test_fit_synthetic.py
(counterbalance valve in line A, direct pilot: lowered at two speeds onto the end stop,
held, lifted), of the hidden rig of test_rig_whole_range.py (counterbalance valve with a
damped pilot, a load table with an equivalent mass, a curve-shaped meter-in edge; held,
lowered, held) and of a double counterbalance crane (a valve in either line, line B's pilot
behind a damping orifice). Each active column must match a central difference, of a step
of 1e-6 or, where the column's functions bend within such a step (an orifice's Eq. 2.14
smoothing near dp = 0, e.g. a damped pilot at rest), of 1e-9 or 1e-11 of the state's
scale; at a kink the state sits on or within a step of (a closed poppet at x = 0, a spool
on a sample of its edge table) the one-sided difference into the side the closed form
takes, which is the side the integrator's forward difference took there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import test_fit_synthetic as T
import test_rig_whole_range as R

from hydrobench.config.scenario import load_scenario
from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.model.bench_jacobian import BRANCH_MARGIN_M, core_jacobian, is_closed_form
from hydrobench.model.components import counterbalance as cbv
from hydrobench.simulation.offline import make_plant
from hydrobench.solver.rosenbrock import active_states, difference_scales

REPO = Path(__file__).resolve().parents[1]
DOUBLE = T.CRANE.replace(
    "  solver.rtol: 1e-8\n",
    "  lines.b.counterbalance.parameters: counterbalance_valve\n"
    "  lines.b.counterbalance.pilot_orifice: 0.05 mm\n"
    "  lines.b.counterbalance.pilot_volume: 5 cm^3\n"
    "  lines.b.counterbalance.setting: 60 bar\n"
    "  solver.rtol: 1e-8\n")
"""The crane with a second counterbalance valve in line B, its pilot (from line A) damped."""


def _double(tmp_path: Path):  # noqa: ANN202
    folder = tmp_path / "scenarios"
    folder.mkdir(exist_ok=True)
    (tmp_path / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / "double.yaml"
    path.write_text(DOUBLE.format(duration=15.0, steps=T.STEPS), encoding="utf-8")
    return load_scenario(path)


def _tick_states(scenario) -> tuple[np.ndarray, np.ndarray, list]:  # noqa: ANN001
    """(parameters, edges, [(state, spool input)] after every tick of the scenario)."""
    plant = make_plant(scenario)
    found = []
    for k in range(1, round(scenario.duration * scenario.rate) + 1):
        plant.advance(k / scenario.rate, scenario.stimulus.value((k - 1) / scenario.rate))
        found.append((plant.state.copy(), plant._applied))
    return plant.params.copy(), plant.integrator.edges, found


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple]:
    tmp = tmp_path_factory.mktemp("line_jacobian")
    (tmp / "rig").mkdir()
    (tmp / "double").mkdir()
    rig = R._scenarios(tmp / "rig")
    return {"crane": _tick_states(T.crane(tmp)), "rig": _tick_states(rig["open90"]),
            "double": _tick_states(_double(tmp / "double"))}


def _difference(y: np.ndarray, u: float, p: np.ndarray, edges: np.ndarray, j: int,
                rel: float, side: int = 0) -> np.ndarray:
    """Column j of df/dy by differences of bench_rhs: central (``side`` 0, second order,
    independent of the code) or one-sided (+1 forward, -1 backward)."""
    d = rel * max(abs(y[j]), difference_scales()[j])
    out = np.empty(L.N_OUT)
    up, down = np.empty(L.N_STATE), np.empty(L.N_STATE)
    yp, ym = y.copy(), y.copy()
    yp[j] += d if side >= 0 else 0.0
    ym[j] -= d if side <= 0 else 0.0
    bench_rhs(yp, u, p, edges, up, out)
    bench_rhs(ym, u, p, edges, down, out)
    return (up - down) / ((2.0 if side == 0 else 1.0) * d)


def _matches(column: np.ndarray, ref: np.ndarray, floor: np.ndarray) -> bool:
    # entries far below the column's largest are differences of rounding, too
    floor = floor + 1e-7 * np.max(np.abs(ref))
    return bool(np.all(np.abs(column - ref) <= 1e-3 * np.abs(ref) + floor))


def _converged(column: np.ndarray, coarse: np.ndarray, fine: np.ndarray,
               floor: np.ndarray) -> bool:
    """Within the finest central difference's error, estimated by its distance from the
    next coarser: for dp -> 0 of an orifice (a check valve just shut, p_n = p_chamber),
    where q ~ dp |dp|^0.5 bends within any step the rounding of the pressures allows."""
    return bool(np.all(np.abs(column - fine) <= np.abs(fine - coarse) + 1e-3 * np.abs(fine)
                       + floor))


def _floors(jac: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(N_STATE, N_DYN) absolute tolerances: entries this far below their row's largest
    effect over a state's scale are differences of rounding (a rate's terms cancel)."""
    scales = difference_scales()
    row = np.max(np.abs(jac[:, active]) * scales[active], axis=1)
    floors = np.zeros_like(jac)
    floors[:, active] = 1e-9 * row[:, None] / scales[active]
    return floors


def _on_stop(y: np.ndarray, p: np.ndarray) -> bool:
    return y[L.X] <= BRANCH_MARGIN_M or y[L.X] >= p[L.STROKE] - BRANCH_MARGIN_M


@pytest.mark.parametrize("case", ["crane", "rig", "double"])
def test_closed_form_matches_central_differences_along_the_run(runs, case: str) -> None:
    p, edges, states = runs[case]
    assert is_closed_form(p, edges)
    active = active_states(p)
    taken = 0
    off_stop = 0
    for y, u in states:
        off_stop += not _on_stop(y, p)
        jac = np.full((L.N_STATE, L.N_DYN), np.nan)
        if not core_jacobian(y, u, p, edges, jac):
            assert np.isnan(jac).all()
            continue
        taken += 1
        floors = _floors(jac, active)
        for j in active:
            refs = [_difference(y, u, p, edges, j, rel) for rel in (1e-6, 1e-9, 1e-11)]
            if j == L.U:
                refs += [_difference(y, u, p, edges, j, 1e-7, side) for side in (1, -1)]
            x_max = p[(L.LINE_A if j == L.XCA else L.LINE_B) + L.LINE_COMP + cbv.X_MAX]
            if j in (L.XCA, L.XCB) and (y[j] < 1e-6 * difference_scales()[j]
                                        or y[j] >= x_max):
                refs.append(_difference(y, u, p, edges, j, 1e-7, 1))
            floor = floors[:, j]
            assert any(_matches(jac[:, j], ref, floor) for ref in refs) or _converged(
                jac[:, j], refs[1], refs[2], floor), (
                case, L.STATE_NAMES[j], repr(y[j]), y, jac[:, j], refs)
    # declined on a branch switch only: off the end stops under 10 % of the states; on a
    # stop where the piston is not held firmly (freed, or with the poppet at x_max or a
    # chamber on its floor), which leaves the crane, on its stops 44 % of the time, at 84 %
    assert taken >= 0.9 * off_stop, (taken, off_stop, len(states))
    assert taken >= 0.8 * len(states), (taken, off_stop, len(states))
    if case == "rig":
        assert {L.PNA, L.XCA, L.PPA} <= set(active.tolist())
    if case == "double":
        assert {L.PNA, L.XCA, L.PNB, L.XCB, L.PPB} <= set(active.tolist())


def test_the_runs_cover_lowering_holding_and_lifting(runs) -> None:
    """The poppet open and shut, the pilot above and below its opening, both ways."""
    for case in ("crane", "rig", "double"):
        _, _, states = runs[case]
        v = np.array([y[L.V] for y, _ in states])
        opening = np.array([y[L.XCA] for y, _ in states])
        assert (v < -1e-3).any() and (np.abs(v) < 1e-6).any(), case
        assert (opening == 0.0).any() and (opening > 1e-6).any(), case
    _, _, states = runs["crane"]
    assert (np.array([y[L.V] for y, _ in states]) > 1e-3).any()


def test_other_line_components_and_electronics_are_left_to_differences(runs) -> None:
    p, edges, states = runs["crane"]
    y = states[len(states) // 4][0]
    jac = np.zeros((L.N_STATE, L.N_DYN))
    for index, value in ((L.LINE_A + L.LINE_KIND, L.LINE_FLOW_CONTROL), (L.SUPPLY_MODE, 1.0),
                         (L.RAMP_RATE, 1.0), (L.HYSTERESIS, 0.1), (L.VALVE_COMP_ON, 1.0),
                         (L.ACTUATOR, 1.0), (L.FRICTION_MODEL, 1.0),
                         (L.PILOT_K_B, 1e-10)):        # a damped pilot without its valve
        other = p.copy()
        other[index] = value
        assert not is_closed_form(other, edges), index
        assert not core_jacobian(y, 0.0, other, edges, jac), index
    assert not jac.any()


def test_branch_switches_of_the_line_are_left_to_differences(runs) -> None:
    """The line node and the pilot on their floor with a falling rate, the poppet just
    short of x_max and at the edges of its stop band, the piston at a point of the load
    table."""
    from hydrobench.model.components.damping import STOP_BAND

    p, edges, states = runs["rig"]
    base = next(y for y, _ in states if not _on_stop(y, p) and y[L.XCA] > 2 * STOP_BAND)
    jac = np.zeros((L.N_STATE, L.N_DYN))
    assert core_jacobian(base, 0.0, p, edges, jac)
    x_max = p[L.LINE_A + L.LINE_COMP + cbv.X_MAX]
    # the node drained to the tank through A->T, the poppet shut; the pilot drained into
    # chamber B (fed by P->B, so not falling itself): each on a (raised) floor
    held = next(y for y, _ in states if not _on_stop(y, p) and y[L.XCA] == 0.0)
    floored = p.copy()
    floored[L.P_MIN] = 20e5
    node = held.copy()
    node[L.PB] = 60e5
    node[L.U] = -5.0
    pilot = held.copy()
    pilot[L.V] = 0.0
    pilot[L.PB] = floored[L.P_MIN] - 1e5
    pilot[L.U] = -5.0
    for y, i in ((node, L.PNA), (pilot, L.PPA)):
        y[i] = floored[L.P_MIN] + 1e5
        assert core_jacobian(y, 0.0, floored, edges, jac), i
        y[i] = floored[L.P_MIN]
        assert not core_jacobian(y, 0.0, floored, edges, jac), i
    table = base.copy()
    table[L.X] = 0.2                        # a point of the rig's table (0, 100, 200, 300 mm)
    cases = [table]
    for x in (x_max - 1e-10, STOP_BAND, x_max - STOP_BAND):
        opening = base.copy()
        opening[L.XCA] = x
        cases.append(opening)
    for k, y in enumerate(cases):
        jac[:] = 0.0
        assert not core_jacobian(y, 0.0, p, edges, jac), (k, y)
        assert not jac.any()
