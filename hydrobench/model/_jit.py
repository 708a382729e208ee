"""The one place the physics core chooses its compiler.

Every kernel of the core is a plain Python function decorated with :func:`kernel`.
With numba installed the kernels are compiled and cached on disk, so that a plant
tick costs microseconds; ``HYDROBENCH_NO_JIT=1`` runs the very same functions as
plain Python, which is slow but handy for debugging.

numba is imported on the first call of a kernel from Python, not when the model is
imported (:class:`Deferred`): importing numba and setting up its compiler take about
0.6 s, which a process that integrates with the ahead-of-time compiled solver
(``hydrobench.solver.aot``) never pays. At that first call every kernel becomes a numba
dispatcher and the modules' names are rebound to them, so compiled callers see
dispatchers as before.

numba checks a cached kernel against its own source file only, not against the
kernels it calls in other files, so an edited component could leave stale machine
code in its callers' caches. The cache therefore lives in a directory named after a
hash of every source file of the core (``~/.cache/hydrobench/numba-<hash>``, or
below ``HYDROBENCH_CACHE_DIR``): any edit starts a fresh cache.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import threading
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

from hydrobench.model.cache import cache_root

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("HYDROBENCH_NO_JIT", "") not in ("1", "true", "yes")

_PACKAGE = Path(__file__).resolve().parents[1]
_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}
"""numba's options of every kernel; the ahead-of-time build uses the same semantics."""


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


class Deferred:
    """A kernel whose numba dispatcher is made on first use (see the module's docstring).

    Calling it from Python compiles (or loads from the cache) like the dispatcher would;
    :attr:`py_func` is the plain function, as on a numba dispatcher.
    """

    def __init__(self, func: Callable[..., Any]) -> None:
        functools.update_wrapper(self, func)
        self.py_func = func
        self.dispatcher: Any = None

    def __call__(self, *args: Any) -> Any:
        if self.dispatcher is None:
            activate()
        return self.dispatcher(*args)

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        return _by_name, (self.py_func.__module__, self.py_func.__qualname__)

    def __repr__(self) -> str:
        return f"<kernel {self.py_func.__module__}.{self.py_func.__qualname__}>"


def _by_name(module: str, name: str) -> Any:
    """The kernel ``module.name`` as that module holds it now (unpickling a Deferred)."""
    __import__(module)
    return getattr(sys.modules[module], name)


_deferred: list[Deferred] = []
_lock = threading.Lock()
_numba: Any = None
"""The numba module once :func:`activate` ran."""


def _compile(func: Callable[..., Any]) -> Any:
    return _numba.njit(**_OPTIONS)(func)


def activate() -> None:
    """Import numba and make every kernel a dispatcher; the names in hydrobench's
    modules that held the :class:`Deferred` kernels are rebound to the dispatchers.
    Idempotent and thread-safe; later :func:`kernel` calls compile directly."""
    global _numba
    if not JIT_ENABLED:
        return
    with _lock:
        if _numba is not None:
            return
        import numba
        from numba.core.typing.typeof import typeof_impl

        numba.config.CACHE_DIR = str(cache_dir())

        @typeof_impl.register(Deferred)
        def _typeof_deferred(value: Deferred, context: Any) -> Any:
            return typeof_impl(value.dispatcher, context)

        _numba = numba
        for deferred in _deferred:
            deferred.dispatcher = _compile(deferred.py_func)
        for name, module in list(sys.modules.items()):
            if name == "hydrobench" or name.startswith("hydrobench."):
                names = vars(module)
                for attr, value in list(names.items()):
                    if isinstance(value, Deferred):
                        names[attr] = value.dispatcher


def compiled(func: Any) -> Any:
    """The numba dispatcher of a kernel (numba activated first), for passing a kernel as a
    first-class function value to compiled code, which cannot take a :class:`Deferred`;
    anything else is returned as it is."""
    if isinstance(func, Deferred):
        activate()
        return func.dispatcher
    return func


def activated() -> bool:
    """Whether numba has been imported for the kernels in this process."""
    return _numba is not None


if JIT_ENABLED:

    def kernel(func: F) -> F:
        """Compile ``func`` in nopython mode (on its first use), caching the machine code
        on disk; the compiled call releases the GIL (an offline run integrates in a
        worker thread)."""
        with _lock:
            if _numba is not None:
                return _compile(func)
            deferred = Deferred(func)
            _deferred.append(deferred)
        return deferred  # type: ignore[return-value]

else:

    def kernel(func: F) -> F:
        """Leave ``func`` as plain Python (numba disabled)."""
        return func
