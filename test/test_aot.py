"""The solver compiled ahead of time (hydrobench.solver.aot): the same bags as numba's
JIT kernels, a start-up without numba, a damaged library ignored, the GIL released."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from hydrobench.model._jit import cache_dir
from hydrobench.solver import aot

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / 'config' / 'scenarios'

pytestmark = pytest.mark.skipif(
    shutil.which('cc') is None and shutil.which('gcc') is None
    or not (Path(sysconfig.get_paths()['include']) / 'Python.h').is_file(),
    reason="the ahead-of-time build needs a C compiler and Python's headers")


@pytest.fixture(scope='module')
def library() -> Path:
    """The library of this source in the user's cache (built now if it is not there: what
    ``hydrobench compile`` does), as a subprocess so this process keeps its own kernels."""
    done = subprocess.run([sys.executable, '-m', 'hydrobench', 'compile'], capture_output=True,
                          text=True, check=True, cwd=REPO)
    path = aot.library_path()
    assert str(path) in done.stdout
    assert path.is_file()
    return path


def _private_cache(tmp_path: Path, library: Path | None) -> dict[str, str]:
    """An environment with a private cache sharing numba's kernels and, if given, a copy
    of the library (which the test may then damage)."""
    cache = tmp_path / 'cache'
    cache.mkdir(parents=True)
    cache_dir().mkdir(parents=True, exist_ok=True)
    (cache / cache_dir().name).symlink_to(cache_dir(), target_is_directory=True)
    if library is not None:
        shutil.copytree(library.parent, cache / library.parent.name)
    return {**os.environ, 'HYDROBENCH_CACHE_DIR': str(cache)}


PROBE = '''
import sys
from hydrobench.simulation.runs import simulate
from hydrobench.solver import aot
simulate(sys.argv[1], bag=sys.argv[2], overwrite=True)
heavy = sorted(m for m in ('numba', 'llvmlite', 'scipy', 'numpy.ma')
               if m in sys.modules)
print(aot.using_library(), ','.join(heavy) or '-')
'''


def _simulate(scenario: str, bag: Path, env: dict[str, str]) -> tuple[bool, list[str]]:
    out = subprocess.run([sys.executable, '-c', PROBE, str(SCENARIOS / scenario), str(bag)],
                         capture_output=True, text=True, check=True, env=env, cwd=REPO)
    used, heavy = out.stdout.split()[-2:]
    return used == 'True', [] if heavy == '-' else heavy.split(',')


@pytest.mark.parametrize('scenario', ['open_loop_step.yaml', 'position_servo.yaml'])
def test_library_writes_the_bag_of_the_jit_kernels(library: Path, tmp_path: Path,
                                                   scenario: str) -> None:
    """Byte for byte, and a run with the library and a cached rest state imports neither
    numba nor scipy (nor numpy.ma, which np.unique would pull in)."""
    env = _private_cache(tmp_path, library)
    used, _ = _simulate(scenario, tmp_path / 'warm' / 'bag', env)  # keeps the rest state
    assert used
    used, heavy = _simulate(scenario, tmp_path / 'aot' / 'bag', env)
    assert used and heavy == []
    used, heavy = _simulate(scenario, tmp_path / 'jit' / 'bag', {**env, 'HYDROBENCH_AOT': '0'})
    assert not used and 'numba' in heavy
    assert (tmp_path / 'aot' / 'bag' / 'bag.mcap').read_bytes() == (
        tmp_path / 'jit' / 'bag' / 'bag.mcap').read_bytes()


CHECK = 'from hydrobench.solver import aot; print(aot.using_library())'


def _uses_library(env: dict[str, str]) -> bool:
    out = subprocess.run([sys.executable, '-c', CHECK], capture_output=True, text=True,
                         check=True, env=env, cwd=REPO)
    return out.stdout.strip() == 'True'


def test_a_damaged_or_missing_library_falls_back_to_the_jit_kernels(library: Path,
                                                                     tmp_path: Path) -> None:
    env = _private_cache(tmp_path, library)
    copy = Path(env['HYDROBENCH_CACHE_DIR']) / library.parent.name / library.name
    assert _uses_library(env)
    assert not _uses_library({**env, 'HYDROBENCH_AOT': '0'})
    assert not _uses_library({**env, 'HYDROBENCH_NO_JIT': '1'})
    data = bytearray(copy.read_bytes())
    data[len(data) // 2] ^= 0xFF
    copy.write_bytes(bytes(data))
    assert not _uses_library(env)
    copy.write_bytes(library.read_bytes()[:4096])
    assert not _uses_library(env)
    copy.write_bytes(library.read_bytes())
    (copy.parent / 'hb_solver.sha256').unlink()
    assert not _uses_library(env)
    assert not _uses_library(_private_cache(tmp_path / 'empty', None))


def test_the_library_releases_the_gil_during_a_call(library: Path) -> None:
    """While a long schedule integrates in a worker thread, this thread keeps running (an
    offline run writes one chunk while the next integrates). Held, it could not run at all
    between the call's start and end, bar a switch just before the call (margin 20 ms)."""
    module = aot._load(library)
    assert module is not None
    from hydrobench.config.scenario import load_scenario
    from hydrobench.simulation.plant import Plant

    plant = Plant(load_scenario(SCENARIOS / 'open_loop_step.yaml').bench)
    ticks = 40_000
    times = np.arange(ticks + 1) * 1e-3
    commands = np.where(times[:-1] > 1.0, -2.0, 0.0)
    record = np.zeros(ticks + 1, dtype=bool)
    states = np.empty((0, len(plant.state)))
    outputs = np.empty((0, len(plant.integrator.outputs)))
    span: list[float] = []
    done = threading.Event()

    def integrate() -> None:
        span.append(time.perf_counter())
        module.integrate_schedule(plant.state.copy(), times, commands, np.empty(0), record,
                                  plant.integrator.step, False, 1e-6, plant.params,
                                  plant.integrator.edges, states, outputs,
                                  plant.integrator.step)
        span.append(time.perf_counter())
        done.set()

    worker = threading.Thread(target=integrate)
    beats: list[float] = []
    worker.start()
    while not done.is_set():
        beats.append(time.perf_counter())
        time.sleep(0.0005)
    worker.join()
    start, end = span
    assert end - start > 0.1, 'the schedule is too short to tell'
    inside = [t for t in beats if start + 0.02 < t < end - 0.02]
    assert len(inside) > 10


def test_an_unwritable_cache_is_one_error_line(tmp_path: Path) -> None:
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a folder')
    env = {**os.environ, 'HYDROBENCH_CACHE_DIR': str(blocker / 'cache')}
    done = subprocess.run([sys.executable, '-m', 'hydrobench', 'compile'], capture_output=True,
                          text=True, env=env, cwd=REPO)
    assert done.returncode == 2
    assert done.stderr.startswith('hydrobench: error: cannot write the library into ')
    assert 'Traceback' not in done.stderr
