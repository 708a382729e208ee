"""Figures of the calibration report: measured, before and after the fit, and residuals.

One figure per record: for each fitted signal a panel with the measured signal, the model
with the start values and with the fitted ones, and beneath it a smaller panel of the
residuals (model - measured) before and after; the fit window is shaded. Display units as
the course shows them (bar gauge, mm, l/min). Imported lazily (matplotlib, Agg backend).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hydrobench.io.mapping import display_unit  # noqa: E402


def record_figure(run: Any, signals: Sequence[str], path: str | os.PathLike[str], *,
                  actuator: str = "cylinder", p_atm: float = 101325.0, title: str = "") -> None:
    """Write the figure of one record (a fit's RunFit) to ``path`` (PNG or SVG)."""
    n = len(signals)
    fig, axes = plt.subplots(2 * n, 1, sharex=True, figsize=(8.5, 3.3 * n + 0.5),
                             gridspec_kw={"height_ratios": [3, 1] * n}, squeeze=False)
    t = run.time
    lo, hi = t[run.mask][0], t[run.mask][-1]
    for i, name in enumerate(signals):
        unit, factor, gauge = display_unit(name, actuator)
        offset = p_atm if gauge else 0.0

        def shown(values: np.ndarray, offset: float = offset, factor: float = factor
                  ) -> np.ndarray:
            return (values - offset) / factor

        ax, res = axes[2 * i, 0], axes[2 * i + 1, 0]
        ax.plot(t, shown(run.measured[name]), color="0.55", lw=0.8, label="measured")
        ax.plot(t, shown(run.before[name]), color="tab:blue", ls="--", lw=1.0, label="before")
        ax.plot(t, shown(run.after[name]), color="tab:red", lw=1.0, label="after")
        ax.set_ylabel(f"{name} ({unit})")
        res.plot(t, (run.before[name] - run.measured[name]) / factor, color="tab:blue",
                 lw=0.6, ls="--")
        res.plot(t, (run.after[name] - run.measured[name]) / factor, color="tab:red", lw=0.6)
        res.axhline(0.0, color="0.3", lw=0.5)
        res.set_ylabel("residual", fontsize=8)
        for a in (ax, res):
            a.grid(True, alpha=0.3)
            if lo > t[0] or hi < t[-1]:
                a.axvspan(lo, hi, color="tab:green", alpha=0.06)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
