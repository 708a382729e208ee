"""The bench as an FMI 2.0 co-simulation FMU (pythonfmu): a layer above simulation.

:func:`export_fmu` packs a scenario's plant; the slave (``slave.py``) runs
:class:`hydrobench.simulation.plant.Plant` inside the importing tool.
"""

from hydrobench.fmu.export import FmuError, export_fmu

__all__ = ["FmuError", "export_fmu"]
