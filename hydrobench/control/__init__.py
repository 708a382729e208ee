"""Controllers of the bench loops (pure Python, shared by the controller node and tools)."""

from hydrobench.control.pid import PID, PIDGains

__all__ = ["PID", "PIDGains"]
