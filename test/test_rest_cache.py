"""The rest-state cache of Plant.settle: the second plant of a bench reads back exactly the
floats the root finder returned; a corrupt entry or an unwritable cache is recomputed."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hydrobench.model import layout as L
from hydrobench.model.bench import bench_rhs
from hydrobench.model.cache import _MAGIC, entry_path, load_entry, store_entry
from hydrobench.simulation.plant import REST_CACHE, Plant

BAR = 1e5


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty private cache directory (the kernels stay in numba's, set at import)."""
    monkeypatch.setenv('HYDROBENCH_CACHE_DIR', str(tmp_path / 'cache'))
    return tmp_path / 'cache'


def _entries(cache: Path) -> list[Path]:
    return sorted((cache / REST_CACHE).glob('*.bin'))


def _no_root_finder(self: Plant, command: float) -> None:
    raise AssertionError('the root finder ran on a cache hit')


def test_the_second_plant_reads_the_root_finders_state(cache: Path, bench: dict[str, Any],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    first = Plant(bench).state.copy()
    (entry,) = _entries(cache)
    monkeypatch.setattr(Plant, '_solve_rest', _no_root_finder)
    second = Plant(copy.deepcopy(bench)).state.copy()
    assert second.tobytes() == first.tobytes()
    assert _entries(cache) == [entry]
    # the kept state is a rest state: the pressures' rates vanish (they are ~1e9 Pa/s
    # away from it), checked on the right-hand side itself
    plant = Plant(bench)
    dy, out = np.empty(L.N_STATE), np.empty(L.N_OUT)
    bench_rhs(plant.state.copy(), plant.state[L.U], plant.params, plant.integrator.edges, dy,
              out)
    assert abs(dy[L.PA]) < 10.0 and abs(dy[L.PB]) < 10.0
    assert abs(plant.state[L.PA] - plant.state[L.PB]) > 1 * BAR  # a loaded, not a trivial rest


def test_another_bench_gets_its_own_entry(cache: Path, bench: dict[str, Any]) -> None:
    low = Plant(bench).state.copy()
    other = copy.deepcopy(bench)
    other['supply']['pressure'] = 0.8 * bench['supply']['pressure']
    high = Plant(other).state.copy()
    assert len(_entries(cache)) == 2
    assert not np.array_equal(low, high)
    assert Plant(other).state.tobytes() == high.tobytes()


@pytest.mark.parametrize('damage', ['truncated', 'flipped', 'empty', 'foreign'])
def test_a_corrupt_entry_is_recomputed(cache: Path, bench: dict[str, Any], damage: str) -> None:
    expected = Plant(bench).state.copy()
    (entry,) = _entries(cache)
    data = entry.read_bytes()
    if damage == 'truncated':
        entry.write_bytes(data[: len(data) // 2])
    elif damage == 'flipped':
        at = len(_MAGIC) + 8 * L.PA + 3
        entry.write_bytes(data[:at] + bytes([data[at] ^ 0x40]) + data[at + 1:])
    elif damage == 'empty':
        entry.write_bytes(b'')
    else:  # a sound entry of another key, under this key's name
        store_entry(REST_CACHE, b'another key', data[len(_MAGIC):len(_MAGIC) + 8 * L.N_STATE])
        entry.write_bytes(entry_path(REST_CACHE, b'another key').read_bytes())
    assert Plant(bench).state.tobytes() == expected.tobytes()
    assert entry.read_bytes() == data  # rewritten whole


def test_an_unwritable_cache_is_no_error(tmp_path: Path, bench: dict[str, Any],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / 'not_a_dir'
    blocker.write_text('a file where the cache directory should be')
    monkeypatch.setenv('HYDROBENCH_CACHE_DIR', str(blocker))
    first = Plant(bench).state.copy()
    assert Plant(bench).state.tobytes() == first.tobytes()
    assert blocker.read_text() == 'a file where the cache directory should be'


def test_entries_round_trip_and_check_their_key(cache: Path) -> None:
    assert load_entry('kind', b'key') is None
    store_entry('kind', b'key', b'\x00payload\xff')
    assert load_entry('kind', b'key') == b'\x00payload\xff'
    assert load_entry('kind', b'other key') is None
    store_entry('kind', b'key', b'')
    assert load_entry('kind', b'key') == b''


def test_old_entries_are_pruned(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from hydrobench.model import cache as store

    for k in range(30):
        store_entry('kind', f'key {k}'.encode(), b'x')
        os.utime(entry_path('kind', f'key {k}'.encode()), ns=(k * 10**9, k * 10**9))
    store.prune('kind', 10)
    kept = {p.name for p in (cache / 'kind').glob('*.bin')}
    assert kept == {entry_path('kind', f'key {k}'.encode()).name for k in range(20, 30)}
    monkeypatch.setattr(store, 'KEEP', 5)
    for k in range(300):  # about one new key in 32 prunes
        store_entry('many', f'key {k}'.encode(), b'x')
    left = len(list((cache / 'many').glob('*.bin')))
    assert 5 <= left < 100


def test_old_compiled_code_folders_go_only_when_stale_and_beyond_the_newest(
        cache: Path) -> None:
    """prune_folders keeps the current folder, the 2 newest others, and any other used
    within the last week; older ones beyond those go."""
    import os
    import time

    from hydrobench.model.cache import STALE_S, prune_folders

    now = time.time()
    ages_days = {'numba-current': 30, 'numba-a': 20, 'numba-b': 21, 'numba-c': 3,
                 'numba-d': 40, 'numba-e': 50, 'aot-x': 90}
    for name, days in ages_days.items():
        (cache / name).mkdir(parents=True)
        os.utime(cache / name, (now - days * 86400, now - days * 86400))
    assert STALE_S == 7 * 86400
    prune_folders('numba-', cache / 'numba-current', keep=2)
    left = sorted(p.name for p in cache.iterdir())
    # newest two besides the current: c (3 days) and a (20); b, d, e are older and stale
    assert left == ['aot-x', 'numba-a', 'numba-c', 'numba-current']
    prune_folders('numba-', cache / 'numba-current', keep=0, stale_s=25 * 86400)
    assert sorted(p.name for p in cache.iterdir()) == ['aot-x', 'numba-a', 'numba-c',
                                                       'numba-current']
