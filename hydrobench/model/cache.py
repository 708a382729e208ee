"""Where hydrobench keeps what it can rebuild: compiled kernels, message definitions."""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    """``$HYDROBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/hydrobench`` (``~/.cache/hydrobench``)."""
    return Path(os.environ.get("HYDROBENCH_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hydrobench"))
