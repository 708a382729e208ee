"""The fast paths of compare give the numbers of the plain ones: signals correlated in one
transform call, compared in threads, and the mismatch computed in reused buffers."""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import pytest

import hydrobench.analysis.compare as C


def _pairs(n: int, delays: tuple[float, ...], seed: int = 3
           ) -> list[tuple[np.ndarray, np.ndarray]]:
    """(reference, candidate) records of n samples, each candidate the reference delayed by
    the given number of samples (linear interpolation) plus a little noise."""
    rng = np.random.default_rng(seed)
    k = np.arange(n, dtype=np.float64)
    pairs = []
    for j, d in enumerate(delays):
        a = np.sin(k / (40.0 + 7 * j)) + 0.4 * np.sin(k / (9.0 + j)) + 0.05 * rng.normal(size=n)
        b = np.interp(k - d, k, a) + 0.01 * rng.normal(size=n)
        pairs.append((a, b))
    return pairs


def test_pairs_correlated_together_give_each_pairs_own_lag() -> None:
    delays = (3.3, -7.6, 0.0, 12.25, 1.5)
    pairs = _pairs(5000, delays)
    together = C._peak_lags(pairs, 50)
    alone = [C._peak_lag(a, b, 50) for a, b in pairs]
    assert together == alone  # bit for bit: one call for all, one call each
    for lag, d in zip(together, delays, strict=True):
        assert isinstance(lag, float) and lag == pytest.approx(-d, abs=0.05)


def test_batched_correlation_rows_are_the_single_correlations() -> None:
    rng = np.random.default_rng(9)
    a = [rng.normal(size=3000) for _ in range(3)]
    b = [rng.normal(size=2500) for _ in range(3)]
    rows = C._correlate_many(a, b, -200, 300)
    for x, y, row in zip(a, b, rows, strict=True):
        assert np.array_equal(row, C._correlate(x, y, -200, 300))
        direct = np.array([np.dot(x[max(0, L):min(len(x), len(y) + L)],
                                  y[max(0, -L):min(len(y), len(x) - L)])
                           for L in range(-200, 301)])
        np.testing.assert_allclose(row, direct, rtol=1e-9, atol=1e-9 * np.abs(direct).max())


def test_a_constant_pair_fails_alone_among_others() -> None:
    pairs = _pairs(4000, (2.0, 5.0))
    pairs.insert(1, (np.ones(4000), pairs[0][1]))
    found = C._peak_lags(pairs, 40)
    assert isinstance(found[1], C.CompareError) and 'constant' in str(found[1])
    assert found[0] == C._peak_lag(*pairs[0], 40) and found[2] == C._peak_lag(*pairs[2], 40)
    assert math.isnan(C.delay(*pairs[1], 1e-3, 0.04))


def test_threads_and_one_transform_call_change_no_metric(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """A record long enough for the threaded path, compared as is and with every fast path
    turned off (one signal after the other, one transform call per pair)."""
    n = C._THREADED_SAMPLES + 2000
    t = np.arange(n) * 1e-3
    pairs = _pairs(n, (4.4, -2.2, 9.0, 0.75))
    ref = {f's{j}': (t, a) for j, (a, _) in enumerate(pairs)}
    cand = {f's{j}': (t + 2e-4, b) for j, (_, b) in enumerate(pairs)}
    fast = C.compare(ref, cand, align_method='none', delay_max_lag=0.05)
    monkeypatch.setattr(C, '_THREADED_SAMPLES', 10 * n)
    monkeypatch.setattr(C, '_BATCH_BYTES', 1)
    plain = C.compare(ref, cand, align_method='none', delay_max_lag=0.05)
    assert fast.metrics == plain.metrics
    for j, (_, d) in enumerate(zip(pairs, (4.4, -2.2, 9.0, 0.75), strict=True)):
        assert fast.metrics[f's{j}'].delay == pytest.approx(d * 1e-3 + 2e-4, abs=2e-4)
    one = {name: C.metrics(fast.time, fast.reference[name], fast.candidate[name],
                           max_lag=0.05) for name in ref}
    assert one == fast.metrics


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs')
def test_transform_groups_run_in_threads_with_the_serial_lags(monkeypatch: pytest.MonkeyPatch
                                                               ) -> None:
    """On a long record the groups of pairs transformed together run in threads, sharing
    the memory budget (so smaller groups); the lags are those of the serial groups."""
    n = C._THREADED_SAMPLES + 2000
    shifts = (4.4, -2.2, 9.0, 0.75, -6.5)
    pairs = _pairs(n, shifts)
    lo, hi = C._lag_window(n, n, 40)
    per_pair = 8 * 2 * n + 24 * C._fast_len(max(n - lo, hi + n))
    monkeypatch.setattr(C, '_BATCH_BYTES', 4 * per_pair)  # 4 pairs a group when serial
    threads: dict[int, list[int]] = {}
    many = C._correlate_many

    def traced(a: list[np.ndarray], b: list[np.ndarray], lo: int, hi: int
               ) -> list[np.ndarray]:
        threads.setdefault(threading.get_ident(), []).append(len(a))
        return many(a, b, lo, hi)

    monkeypatch.setattr(C, '_correlate_many', traced)
    threaded = C._peak_lags(pairs, 40)
    groups = sorted(k for sizes in threads.values() for k in sizes)
    assert len(threads) >= 2 and groups == [1, 2, 2]
    threads.clear()
    monkeypatch.setattr(C, '_THREADED_SAMPLES', 10 * n)
    serial = C._peak_lags(pairs, 40)
    assert sorted(k for sizes in threads.values() for k in sizes) == [2, 3]
    assert threaded == serial
    assert threaded == pytest.approx([-s for s in shifts], abs=0.26)
