"""Errors of the bag I/O layer."""

from __future__ import annotations

from hydrobench.model.errors import HydrobenchError


class BagError(HydrobenchError):
    """A bag is missing, corrupt, unfinished or used against the topic contract."""
