"""Base exception of hydrobench, so callers can catch every project error at once."""

from __future__ import annotations


class HydrobenchError(Exception):
    """Base class of all errors raised on purpose by hydrobench."""
