"""A third-party reader in a child process (hydrobench.io.isolated): a crash on a damaged
file is an error naming the file; results and exceptions come back as they were."""

from __future__ import annotations

import faulthandler
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from test_fuzz_import import MAT_BASES, MAT_MAP

from hydrobench.io.isolated import isolated
from hydrobench.io.measurement import MeasurementError
from hydrobench.io.measurements import read_measurement


def _crash() -> None:
    os.kill(os.getpid(), signal.SIGSEGV)


def _big(n: int) -> dict[str, np.ndarray]:
    return {'x': np.arange(n, dtype=np.float64)}


def _raise() -> None:
    raise ValueError('bad value in the file')


def test_a_crash_in_the_child_is_the_error_given() -> None:
    with pytest.raises(RuntimeError, match='killed by SIGSEGV'):
        isolated(_crash, error=lambda how: RuntimeError(how))


def test_results_and_exceptions_come_back_as_they_were() -> None:
    got = isolated(_big, 2_000_000, error=RuntimeError)  # 16 MB: more than a pipe holds
    np.testing.assert_array_equal(got['x'], np.arange(2_000_000, dtype=np.float64))
    with pytest.raises(ValueError, match='bad value in the file'):
        isolated(_raise, error=RuntimeError)


def _scipy_crashes(path: Path) -> bool:
    """Whether scipy.io.loadmat, in a forked child, dies by a signal on ``path``."""
    import scipy.io

    pid = os.fork()
    if pid == 0:
        faulthandler.disable()
        try:
            scipy.io.loadmat(path)
        except BaseException:  # noqa: BLE001 - an exception is no crash
            pass
        os._exit(0)
    return os.WIFSIGNALED(os.waitpid(pid, 0)[1])


def test_a_mat_file_that_crashes_scipy_is_an_error_naming_it(tmp_path: Path) -> None:
    """A v5 file with 68 bytes of its header duplicated (found by tools/fuzz_inputs.py)."""
    path = tmp_path / 'damaged.mat'
    path.write_bytes(MAT_BASES['v5'][:173] + MAT_BASES['v5'][105:])
    if not _scipy_crashes(path):
        pytest.skip("this scipy reads the file without crashing: nothing to isolate")
    with pytest.raises(MeasurementError) as caught:
        read_measurement(path, MAT_MAP)
    message = str(caught.value)
    assert str(path) in message and 'crashed' in message and '\n' not in message
