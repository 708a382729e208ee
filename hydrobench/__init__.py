"""hydrobench: a fluid-power test bench (proportional valve, cylinder or motor, pump)
emulated in software that speaks ROS 2."""

__version__ = "0.1.0"
