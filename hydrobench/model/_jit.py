"""The one place the physics core chooses its compiler.

Every kernel of the core is a plain Python function decorated with :func:`kernel`.
With numba installed the kernels are compiled and cached on disk, so that a plant
tick costs microseconds; ``HYDROBENCH_NO_JIT=1`` runs the very same functions as
plain Python, which is slow but handy for debugging.

numba checks a cached kernel against its own source file only, not against the
kernels it calls in other files, so an edited component could leave stale machine
code in its callers' caches. The cache therefore lives in a directory named after a
hash of every source file of the core (``~/.cache/hydrobench/numba-<hash>``, or
below ``HYDROBENCH_CACHE_DIR``): any edit starts a fresh cache.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from hydrobench.model.cache import cache_root

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("HYDROBENCH_NO_JIT", "") not in ("1", "true", "yes")

_PACKAGE = Path(__file__).resolve().parents[1]


@cache
def source_hash() -> str:
    """Short hash of the core's kernel sources (model and solver), read once a process."""
    digest = hashlib.sha256()
    for folder in ("model", "solver"):
        for path in sorted((_PACKAGE / folder).rglob("*.py")):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    """Directory of the compiled kernels of this exact source."""
    return cache_root() / f"numba-{source_hash()}"


if JIT_ENABLED:
    import numba

    numba.config.CACHE_DIR = str(cache_dir())

    def kernel(func: F) -> F:
        """Compile ``func`` in nopython mode, caching the machine code on disk; the
        compiled call releases the GIL (an offline run integrates in a worker thread)."""
        return numba.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(func)

else:

    def kernel(func: F) -> F:
        """Leave ``func`` as plain Python (numba disabled)."""
        return func
