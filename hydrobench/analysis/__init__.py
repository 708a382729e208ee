"""Offline control analysis of the bench: no ROS, plain numpy/scipy on recorded series.

* :mod:`~hydrobench.analysis.metrics`: step-response metrics (rise, overshoot, settling, IAE...)
* :mod:`~hydrobench.analysis.tuning`: Ziegler-Nichols by ultimate gain, reaction curve, relay
* :mod:`~hydrobench.analysis.linear`: linearisation of the bench, hydraulic natural frequency
* :mod:`~hydrobench.analysis.frequency`: sine-sweep and chirp estimates of a frequency response
* :mod:`~hydrobench.analysis.sensitivity`: one-at-a-time elasticities and Morris/Sobol measures
* :mod:`~hydrobench.analysis.fit`: least-squares fit of bench parameters to a measured run
* :mod:`~hydrobench.analysis.plots`: the PNG figures of all of these
"""

from __future__ import annotations

from hydrobench.model.errors import HydrobenchError


class AnalysisError(HydrobenchError):
    """An analysis cannot be done with the given input (too short, no step, bad name...)."""


__all__ = ["AnalysisError"]
