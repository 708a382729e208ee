"""A multi-record fit spread over a local pool or a Dask cluster gives the serial result
exactly (the records and the Jacobian's columns are independent model runs), and its
Jacobian is scipy's '3-point' one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize._numdiff import approx_derivative

from hydrobench.analysis import fit as FT
from hydrobench.analysis.parallel import Workers
from hydrobench.analysis.sensitivity import with_parameters
from hydrobench.config.scenario import load_scenario
from hydrobench.simulation.offline import run

REPO = Path(__file__).resolve().parents[1]
TRUE = {"valve.tau": 0.006, "friction.coulomb_force": 400.0}
START = {"valve.tau": 0.009, "friction.coulomb_force": 250.0}


def _scenario(folder: Path, name: str, volts: float):  # noqa: ANN202
    (folder.parent / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / f"{name}.yaml"
    path.write_text("bench: ../bench.yaml\ncircuit: open_loop\nduration: 0.4 s\n"
                    "output_rate: 200 Hz\nstimulus: {kind: steps, initial: 0 V, "
                    f"steps: [[0.05 s, {volts} V], [0.25 s, 0 V]]}}\n", encoding="utf-8")
    return load_scenario(path)


@pytest.fixture(scope="module")
def records(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    folder = tmp_path_factory.mktemp("fitpar") / "scenarios"
    folder.mkdir()
    made = []
    for name, volts in (("retract", -2.0), ("extend", 3.0)):
        sc = _scenario(folder, name, volts)
        rec = run(with_parameters(sc, TRUE), progress=False)
        made.append(FT.Measurement(rec["time"], rec["command"],
                                   {s: rec[s] for s in ("p_a", "p_b", "position")}, name,
                                   scenario=sc))
    return _scenario(folder, "fit", -2.0), made


def _same(a: FT.FitResult, b: FT.FitResult) -> None:
    np.testing.assert_array_equal(a.fitted, b.fitted)
    np.testing.assert_array_equal(a.std, b.std)
    assert a.evaluations == b.evaluations
    for ra, rb in zip(a.runs, b.runs, strict=True):
        assert ra.nrmse_after == rb.nrmse_after


@pytest.mark.parametrize("jacobian", ["batched", "central"])
def test_two_record_fit_in_two_processes_equals_serial(records: tuple, jacobian: str) -> None:
    scenario, measured = records
    start = with_parameters(scenario, START)
    serial = FT.fit(start, measured, list(TRUE), noise={"p_a": 1e4, "p_b": 1e4,
                                                        "position": 1e-5}, jacobian=jacobian)
    for key, value in zip(TRUE, serial.fitted, strict=True):
        assert value == pytest.approx(TRUE[key], rel=1e-3), key
    pooled = FT.fit(start, measured, list(TRUE), noise={"p_a": 1e4, "p_b": 1e4,
                                                        "position": 1e-5},
                    workers=Workers(jobs=2), jacobian=jacobian)
    _same(serial, pooled)


@pytest.mark.slow
def test_two_record_fit_on_a_local_dask_cluster_equals_serial(records: tuple) -> None:
    distributed = pytest.importorskip("distributed")
    scenario, measured = records
    start = with_parameters(scenario, START)
    noise = {"p_a": 1e4, "p_b": 1e4, "position": 1e-5}
    serial = FT.fit(start, measured, list(TRUE), noise=noise, max_evaluations=3)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        spread = FT.fit(start, measured, list(TRUE), noise=noise, max_evaluations=3,
                        workers=Workers(dask=cluster.scheduler_address))
    _same(serial, spread)


def test_difference_jacobian_is_scipys_three_point() -> None:
    """Central inside the bounds, one-sided next to them, as scipy's approx_derivative."""
    def f(z: np.ndarray) -> np.ndarray:
        return np.array([np.sin(z[0]) * z[1], z[0] ** 3 + np.exp(z[1]), z[0] * z[1] ** 2])

    lo, hi = np.array([0.0, -1.0]), np.array([2.0, 1.0005])
    for z in (np.array([0.7, 0.2]), np.array([1.9995, 1.0])):
        points, steps = FT._difference_points(z, lo, hi)
        ours = FT._difference_jacobian(z, f(z), points, [f(p) for p in points], steps)
        theirs = approx_derivative(f, z, method="3-point", rel_step=FT.DIFF_STEP,
                                   bounds=(lo, hi))
        np.testing.assert_allclose(ours, theirs, rtol=1e-9)
        assert all(lo[j] <= p[j] <= hi[j] for p in points for j in range(2))


def test_a_staged_fit_in_two_processes_equals_serial(tmp_path: Path) -> None:
    """A counterbalance valve's setting and pilot ratio fitted together with the load
    (two stages, the last by Levenberg-Marquardt: hydrobench.analysis.fit_stages) in
    two processes: the serial result exactly, the hidden values back within 3 %."""
    from test_fit_synthetic import BOUNDS, HIDDEN, SENSORS, crane, record

    sc = crane(tmp_path)
    keys = ["cylinder.load_force", "lines.a.counterbalance.setting",
            "lines.a.counterbalance.pilot_ratio"]
    measured = record(sc, HIDDEN, 7, SENSORS)
    start = with_parameters(sc, {**HIDDEN, **{k: f * HIDDEN[k] for k, f in
                                              zip(keys, (1.2, 1.3, 0.8), strict=True)}})
    serial = FT.fit(start, measured, keys, bounds=BOUNDS)
    for key, value in zip(keys, serial.fitted, strict=True):
        assert value == pytest.approx(HIDDEN[key], rel=0.03), key
    _same(serial, FT.fit(start, measured, keys, bounds=BOUNDS, workers=Workers(jobs=2)))
