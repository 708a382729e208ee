"""The valve-modelling chapter's test circuits, one small self-contained model per module.

Each circuit builds its right-hand side from the kernels of
:mod:`hydrobench.model.components`, enforces the chapter's boundaries (0 <= x <= x_max,
p >= 0) by bounded rates and a projection after each step, and runs either offline
(scipy ``solve_ivp``, BDF) for the figures or at the real-time step with the
L-stable fixed-step integrator of :mod:`hydrobench.circuits.stepper`.
Circuits take the SI values of their component file (read by
``hydrobench.config.components.shipped``); ``hydrobench valve-figures -o docs/figures``
writes every figure.
"""
