"""The batched Jacobian of a fit (analysis.fit_jacobian, solver.batch): its differences are
those of tightly integrated separate runs, its fit lands where the central method's does
(within the reported standard deviations, no record worse), and a perturbed bench's rest
state solved from a nearby one is the one the full settle finds."""

from __future__ import annotations

import numpy as np
import pytest
from test_fit_synthetic import SENSORS, SHORT, crane, record

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import fit as FT
from hydrobench.analysis import fit_jacobian as FJ
from hydrobench.analysis.sensitivity import with_parameters
from hydrobench.simulation.offline import make_plant

HIDDEN = {"cylinder.load_force": 11000.0, "valve.nominal_flow": 40 / 60000}
"""N, m^3/s: the short crane's unknown bench."""


@pytest.fixture(scope="module")
def short_crane(tmp_path_factory: pytest.TempPathFactory) -> tuple:
    sc = crane(tmp_path_factory.mktemp("fitjac"), 3.5, SHORT)
    return sc, record(sc, HIDDEN, 5, SENSORS)


def test_batched_differences_are_those_of_tight_separate_runs(short_crane: tuple) -> None:
    """Each perturbed set's difference to the nominal, from one batched call at rtol 1e-6,
    against the difference of two separate runs at rtol 1e-10 (their step noise some 1e-7
    of the difference): within 2 % of its largest value."""
    sc, measured = short_crane
    base = with_parameters(sc, HIDDEN)
    perturbed = {k: {**HIDDEN, k: v * 1.001} for k, v in HIDDEN.items()}
    runs = FJ.batch_replay([base, *(with_parameters(sc, p) for p in perturbed.values())],
                           measured, 1e-6, FJ.Driving(FT.driven, FT.spool_driven,
                                                      FT.FIT_SIGNALS))
    ref0 = FT.replay(base, measured, rtol=1e-10)
    for k, values in enumerate(perturbed.values(), start=1):
        ref = FT.replay(with_parameters(sc, values), measured, rtol=1e-10)
        for s in ("p_a", "p_b", "position"):
            expected = ref[s] - ref0[s]
            got = runs[k][s] - runs[0][s]
            assert np.max(np.abs(got - expected)) < 0.02 * np.max(np.abs(expected)), s


def test_batched_fit_lands_where_the_central_one_does(short_crane: tuple) -> None:
    sc, measured = short_crane
    keys = list(HIDDEN)
    start = with_parameters(sc, {k: f * HIDDEN[k] for k, f in zip(keys, (0.6, 1.5),
                                                                    strict=True)})
    old = FT.fit(start, measured, keys, jacobian="central")
    new = FT.fit(start, measured, keys)
    for key, a, b, s in zip(keys, new.fitted, old.fitted, new.std, strict=True):
        assert abs(a - b) < s, key
        assert a == pytest.approx(HIDDEN[key], rel=0.03), key
    for signal, nrmse in new.runs[0].nrmse_after.items():
        assert nrmse <= old.runs[0].nrmse_after[signal] * 1.001 + 1e-6, signal


def test_both_methods_minimise_the_same_residuals(short_crane: tuple) -> None:
    """The residual runs go at the fit's rtol with either Jacobian (only the batched
    Jacobian's own runs at BATCH_RTOL): the same floats at the start point."""
    sc, measured = short_crane
    keys = list(HIDDEN)
    start = with_parameters(sc, {k: f * HIDDEN[k] for k, f in zip(keys, (0.6, 1.5),
                                                                    strict=True)})
    old = FT.fit(start, measured, keys, jacobian="central", max_evaluations=1)
    new = FT.fit(start, measured, keys, max_evaluations=1)
    assert new.cost_before == old.cost_before
    loose = FT.fit(start, measured, keys, max_evaluations=1, rtol=FJ.BATCH_RTOL)
    assert loose.cost_before != old.cost_before


def test_a_rest_state_solved_from_a_nearby_one_is_the_settled_one(short_crane: tuple) -> None:
    """The counterbalance crane's rest with the load 0.1 % heavier: from the nominal's rest
    state (root finder only) as from the full settle (march to rest, root finder)."""
    sc, measured = short_crane
    nominal = make_plant(FT.driven(with_parameters(sc, HIDDEN), measured))
    heavier = FT.driven(with_parameters(sc, {**HIDDEN, "cylinder.load_force": 11011.0}),
                        measured)
    near = make_plant(heavier, rest_guess=nominal.state)
    cold = make_plant(heavier)
    assert not np.array_equal(near.state, nominal.state)
    np.testing.assert_allclose(near.state, cold.state, rtol=1e-7, atol=1e-9)


def test_an_unknown_jacobian_is_refused(short_crane: tuple) -> None:
    sc, measured = short_crane
    with pytest.raises(AnalysisError, match="jacobian must be one of"):
        FT.fit(sc, measured, ["cylinder.load_force"], jacobian="forward")


def test_split_does_not_depend_on_the_workers() -> None:
    """Seven columns of two records: chunks of whole columns (both points of a column on
    one step sequence), the nominal first in each and integrated only with a one-sided
    column; the split is a function of the columns alone."""
    z = np.ones(7)
    lo, hi = np.zeros(7), np.full(7, 2.0)
    hi[5] = 1.0005                       # column 5 lies next to its upper bound: one-sided
    points, steps = FJ._difference_points(z, lo, hi)
    assert [kind for _, kind in steps] == [0, 0, 0, 0, 0, 1, 0]
    items = FJ.batch_items(z, points, steps, 2)
    assert [i for _, i, _ in items] == [0, 0, 1, 1]
    assert all(zs[0] is z and len(zs) - 1 <= 2 * FJ.CHUNK_COLUMNS for zs, _, _ in items)
    assert [lead for _, _, lead in items] == [False, True, False, True]
    chunked = [p for zs, i, _ in items if i == 0 for p in zs[1:]]
    assert all(a is b for a, b in zip(chunked, points, strict=True))
    assert FJ.batch_items(z, points, steps, 2) == items


def test_chunked_jacobian_takes_each_difference_in_its_own_chunk() -> None:
    """A linear residual f = A z + c through batch_items, gather and chunked_jacobian, each
    member's signals its residual: J equals A for central and one-sided columns."""
    rng = np.random.default_rng(3)
    a, c = rng.normal(size=(5, 7)), rng.normal(size=5)
    z, lo, hi = np.ones(7), np.zeros(7), np.full(7, 2.0)
    hi[5] = 1.0005
    points, steps = FJ._difference_points(z, lo, hi)
    items = FJ.batch_items(z, points, steps, 2)
    results = [[({"r": a @ zs[0] + c + i} if lead else None),
                *({"r": a @ q + c + i} for q in zs[1:])] for zs, i, lead in items]
    runs = FJ.gather(results, items, 2, len(steps))
    assert runs[0][0] is None and runs[5][0] is not None

    def stack(sims: list) -> np.ndarray:
        return np.concatenate([sim["r"] for sim in sims])

    np.testing.assert_allclose(FJ.chunked_jacobian(z, points, steps, runs, stack),
                               np.vstack([a, a]), rtol=1e-6, atol=1e-7)
