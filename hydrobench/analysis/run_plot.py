"""Plots of bench runs (matplotlib, no display needed).

Pressures are shown in bar gauge and positions in mm, as the course's figures.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

BAR = 1e5


def plot_run(time: np.ndarray, p_a: np.ndarray, p_b: np.ndarray, position: np.ndarray,
             command: np.ndarray | None, path: str | os.PathLike[str], *,
             p_atm: float = 101325.0, title: str = "", actuator: str = "cylinder") -> None:
    """Write a PNG of pA, pB (bar gauge), the position (mm or rad) and the command.

    ``time`` in s, pressures absolute Pa, position in m (rad for a motor), command V.
    """
    rows = 3 if command is not None else 2
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(8, 2.4 * rows + 0.6))
    axes[0].plot(time, (p_a - p_atm) / BAR, label="p_A")
    axes[0].plot(time, (p_b - p_atm) / BAR, label="p_B")
    axes[0].set_ylabel("pressure (bar gauge)")
    axes[0].legend(loc="best")
    if actuator == "cylinder":
        axes[1].plot(time, position * 1e3, color="tab:green")
        axes[1].set_ylabel("x (mm)")
    else:
        axes[1].plot(time, position, color="tab:green")
        axes[1].set_ylabel("angle (rad)")
    if command is not None:
        axes[2].step(time, command, where="post", color="tab:red")
        axes[2].set_ylabel("command (V)")
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bag(bag: str | os.PathLike[str], path: str | os.PathLike[str], *, title: str = "",
             p_atm: float = 101325.0) -> None:
    """Plot a bench bag's pA, pB, position and command (read back through rosbags)."""
    from hydrobench.io import BagError, read_series_many, topics

    for actuator, joint in (("cylinder", topics.CYLINDER_JOINT_STATE.name),
                            ("motor", topics.MOTOR_JOINT_STATE.name)):
        requests = [(topics.PRESSURE_A.name, None), (topics.PRESSURE_B.name, None),
                    (joint, "position"), (topics.VALVE_COMMAND.name, None)]
        try:
            series = read_series_many(bag, requests)
        except BagError:
            if actuator == "motor":
                raise
            continue
        t, p_a = series[requests[0]]
        p_b = series[requests[1]][1]
        x = series[requests[2]][1]
        u = series[requests[3]][1]
        plot_run(t, p_a, p_b, x, u, path, p_atm=p_atm, title=title, actuator=actuator)
        return
