"""Integrators of the bench model: fixed-step for real time, adaptive for offline runs."""

from hydrobench.solver.integrator import Integrator, SolverError, SolverStats

__all__ = ["Integrator", "SolverError", "SolverStats"]
