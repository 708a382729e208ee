"""The one place the physics core chooses its compiler.

Every kernel of the core is a plain Python function decorated with :func:`kernel`.
With numba installed the kernels are compiled (cached on disk) so that a plant
tick costs microseconds; ``HYDROBENCH_NO_JIT=1`` runs the very same functions as
plain Python, which is slow but handy for debugging.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("HYDROBENCH_NO_JIT", "") not in ("1", "true", "yes")

if JIT_ENABLED:
    import numba

    def kernel(func: F) -> F:
        """Compile ``func`` in nopython mode, caching the machine code on disk."""
        return numba.njit(cache=True, fastmath=False, error_model="numpy")(func)

else:

    def kernel(func: F) -> F:
        """Leave ``func`` as plain Python (numba disabled)."""
        return func
