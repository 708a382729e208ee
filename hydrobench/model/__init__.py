"""The physics core of hydrobench: one small module per component.

Every module documents the equations it implements with the numbers of the
valve-modelling chapter (Eq. 2.x), the course slides or the electrohydraulic
paper. Nothing here imports ROS; the kernels are numba-compiled (see ``_jit``).
"""
