"""Many independent offline runs at once: in this process, in a local process pool
(``jobs``) or on a Dask cluster (``dask``, the address of its scheduler).

A study (sensitivity designs, the records of a multi-record fit) is a list of model
evaluations that do not depend on each other. :func:`evaluate_many` runs them and gives the
results back in order, so a study's result does not depend on where its runs were done
(:class:`Session` keeps one local pool over many such rounds, as a fit's iterations). The
function must be picklable (a module-level function or a dataclass instance with
``__call__``), as every pool needs.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

from hydrobench.analysis import AnalysisError

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Workers:
    """Where a study's runs go: ``jobs`` local processes (1: this process), or the Dask
    scheduler at ``dask`` (e.g. ``tcp://127.0.0.1:8786``), which takes precedence."""

    jobs: int = 1
    dask: str | None = None

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise AnalysisError(f"--jobs must be at least 1, got {self.jobs}")

    @property
    def label(self) -> str:
        """How the runs are spread, for reports."""
        if self.dask:
            return f"dask {self.dask}"
        return "serial" if self.jobs == 1 else f"{self.jobs} processes"


_FUNCTION: Callable[[Any], Any] | None = None
"""The study's function in a pool worker, sent once when the worker starts."""


def _install(function: Callable[[Any], Any]) -> None:
    global _FUNCTION
    _FUNCTION = function


def _call_installed(item: Any) -> Any:
    assert _FUNCTION is not None
    return _FUNCTION(item)


def _apply(function: Callable[[Any], Any], item: Any) -> Any:
    return function(item)


def _pool_context() -> multiprocessing.context.BaseContext:
    """Fork where the platform has it (workers inherit the compiled kernels), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def evaluate_many(function: Callable[[Any], Any], items: Sequence[Any],
                  workers: Workers | None = None,
                  progress: Progress | None = None) -> list[Any]:
    """``[function(item) for item in items]``, spread as ``workers`` says; results in the
    order of ``items``. ``progress(done, total)`` is called as runs finish."""
    workers = workers or Workers()
    total = len(items)
    if workers.dask:
        return _on_dask(function, items, workers.dask, progress)
    if workers.jobs == 1 or total <= 1:
        results = []
        for i, item in enumerate(items):
            results.append(function(item))
            if progress:
                progress(i + 1, total)
        return results
    results: list[Any] = [None] * total
    with ProcessPoolExecutor(max_workers=min(workers.jobs, total), mp_context=_pool_context(),
                             initializer=_install, initargs=(function,)) as pool:
        pending = {pool.submit(_call_installed, item): i for i, item in enumerate(items)}
        done = 0
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                results[pending.pop(future)] = future.result()
                done += 1
                if progress:
                    progress(done, total)
    return results


class Session:
    """Workers kept for a study of many rounds (a fit's iterations): one local pool for all
    of them instead of one per :func:`evaluate_many` call. A context manager; its
    :meth:`map` is ``evaluate_many`` (serial and Dask as there)."""

    def __init__(self, workers: Workers | None = None) -> None:
        self.workers = workers or Workers()
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Session:
        if not self.workers.dask and self.workers.jobs > 1:
            self._pool = ProcessPoolExecutor(max_workers=self.workers.jobs,
                                             mp_context=_pool_context())
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def map(self, function: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``[function(item) for item in items]`` in order, on the kept pool."""
        if self._pool is None or len(items) <= 1:
            return evaluate_many(function, items, self.workers)
        return list(self._pool.map(_apply, [function] * len(items), items))


def _on_dask(function: Callable[[Any], Any], items: Sequence[Any], address: str,
             progress: Progress | None) -> list[Any]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise AnalysisError("--dask needs dask.distributed (pip install 'dask[distributed]')"
                            ) from exc
    try:
        client = Client(address, timeout=float(os.environ.get("HYDROBENCH_DASK_TIMEOUT", 10)))
    except (OSError, TimeoutError) as exc:
        raise AnalysisError(f"--dask {address}: cannot reach the scheduler ({exc})") from exc
    try:
        shared = client.scatter(function, broadcast=True)
        futures = client.map(_apply, [shared] * len(items), list(items), pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        results: list[Any] = [None] * len(futures)
        for done, future in enumerate(as_completed(futures), start=1):
            results[index[future.key]] = future.result()
            if progress:
                progress(done, len(futures))
        return results
    finally:
        client.close()
