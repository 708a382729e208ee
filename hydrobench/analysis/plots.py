"""PNG figures of the control analyses (matplotlib Agg backend, no display needed)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

Path = str | os.PathLike[str]


def _save(fig: Any, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bode(responses: Sequence[Any], path: Path, *, title: str = "",
         marks: dict[str, float | None] | None = None,
         asymptotes: Sequence[tuple[np.ndarray, np.ndarray, str]] = ()) -> None:
    """Bode chart (gain dB, phase deg against Hz) of FrequencyResponse objects on one figure.

    ``marks``: vertical lines at named frequencies (Hz); ``asymptotes``: (f, dB, label) lines.
    """
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 6.4))
    styles = {"linearize": dict(ls="-", lw=2.0), "sweep": dict(ls="none", marker="o", ms=5),
              "chirp": dict(ls="--", lw=1.2), "analytic": dict(ls=":", lw=2.0, color="k")}
    for fr in responses:
        style = styles.get(fr.source, {})
        label = f"{fr.source}: {fr.input} -> {fr.output}" if fr.output else fr.source
        ax_m.semilogx(fr.frequency, fr.magnitude_db, label=label, **style)
        ax_p.semilogx(fr.frequency, fr.phase_deg, label=label, **style)
    for f, db, label in asymptotes:
        ax_m.semilogx(f, db, color="tab:gray", lw=1.0, ls="-.", label=label)
    colors = iter(plt.rcParams["axes.prop_cycle"].by_key()["color"][3:] * 4)
    for name, f in (marks or {}).items():
        if f:
            color = next(colors)
            ax_m.axvline(f, color=color, lw=0.8, alpha=0.7)
            ax_p.axvline(f, color=color, lw=0.8, alpha=0.7, label=f"{name}: {f:.4g} Hz")
    for level in (-45.0, -90.0):
        ax_p.axhline(level, color="tab:gray", lw=0.6, ls=":")
    ax_m.set_ylabel("gain (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("frequency (Hz)")
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_m.legend(loc="best", fontsize=8)
    if marks:
        ax_p.legend(loc="best", fontsize=7)
    if title:
        ax_m.set_title(title)
    _save(fig, path)


def responses(series: Sequence[tuple[str, Any]], path: Path, *, title: str = "",
              ylabel: str = "output", command: bool = True) -> None:
    """Overlay of Response objects (label, response): output and setpoint, and command."""
    rows = 2 if command else 1
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(8, 3.0 * rows + 0.6), squeeze=False)
    ax = axes[0, 0]
    drawn_setpoint = False
    for label, resp in series:
        ax.plot(resp.time, resp.output, label=label, lw=1.2)
        if not drawn_setpoint and np.any(np.isfinite(resp.setpoint)):
            ax.plot(resp.time, resp.setpoint, color="k", ls="--", lw=0.9, label="setpoint")
            drawn_setpoint = True
        if command:
            axes[1, 0].plot(resp.time, resp.command, lw=1.0, label=label)
    ax.set_ylabel(ylabel)
    ax.legend(loc="best", fontsize=8)
    if command:
        axes[1, 0].set_ylabel("command (V)")
    axes[-1, 0].set_xlabel("time (s)")
    for a in axes[:, 0]:
        a.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    _save(fig, path)


def thumb_rules(groups: dict[str, list[tuple[str, Any]]], path: Path, *, title: str = "",
                ylabel: str = "output") -> None:
    """One panel per varied gain (Kp, Ti, Td), each with its x0.5, x1 and x2 responses."""
    fig, axes = plt.subplots(len(groups), 1, sharex=True, figsize=(8, 2.6 * len(groups) + 0.6),
                             squeeze=False)
    for ax, (name, runs) in zip(axes[:, 0], groups.items(), strict=True):
        for label, resp in runs:
            ax.plot(resp.time, resp.output, label=label, lw=1.1)
        if runs:
            ax.plot(runs[0][1].time, runs[0][1].setpoint, color="k", ls="--", lw=0.8)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{name} varied", fontsize=9)
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    _save(fig, path)


def tornado(names: Sequence[str], low: np.ndarray, high: np.ndarray, nominal: float,
            path: Path, *, metric: str = "", delta: float = 0.05,
            global_names: Sequence[str] | None = None, global_values: np.ndarray | None = None,
            global_errors: np.ndarray | None = None, global_label: str = "") -> None:
    """Tornado chart of the metric's change with each parameter at -delta/+delta, sorted by
    effect; a second panel with the global measure when given."""
    panels = 2 if global_values is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(6.5 * panels, 0.5 * len(names) + 2.0),
                             squeeze=False)
    ax = axes[0, 0]
    lo = np.asarray(low) - nominal
    hi = np.asarray(high) - nominal
    order = np.argsort(np.maximum(np.abs(lo), np.abs(hi)))
    y = np.arange(len(names))
    ax.barh(y, lo[order], color="tab:blue", label=f"-{100 * delta:g} %")
    ax.barh(y, hi[order], color="tab:orange", label=f"+{100 * delta:g} %")
    ax.set_yticks(y, [names[i] for i in order])
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel(f"change of {metric} (nominal {nominal:.4g})")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, axis="x", alpha=0.3)
    if global_values is not None and global_names is not None:
        ax2 = axes[0, 1]
        g = np.asarray(global_values)
        gorder = np.argsort(g)
        ax2.barh(np.arange(len(g)), g[gorder], xerr=None if global_errors is None else
                 np.asarray(global_errors)[gorder], color="tab:green")
        ax2.set_yticks(np.arange(len(g)), [global_names[i] for i in gorder])
        ax2.set_xlabel(global_label)
        ax2.grid(True, axis="x", alpha=0.3)
    _save(fig, path)


def fit_comparison(time: np.ndarray, measured: dict[str, np.ndarray],
                   before: dict[str, np.ndarray], after: dict[str, np.ndarray],
                   signals: Sequence[str], path: Path, *, p_atm: float = 101325.0,
                   title: str = "") -> None:
    """Measured, initial-model and fitted-model signals, one panel each (bar, mm)."""
    fig, axes = plt.subplots(len(signals), 1, sharex=True, figsize=(8, 2.4 * len(signals) + 0.6),
                             squeeze=False)
    for ax, name in zip(axes[:, 0], signals, strict=True):
        if name.startswith("p_"):
            scale, offset, unit = 1e-5, p_atm, "bar gauge"
        elif name == "position":
            scale, offset, unit = 1e3, 0.0, "mm"
        else:
            scale, offset, unit = 1.0, 0.0, "SI"
        ax.plot(time, (measured[name] - offset) * scale, color="0.6", lw=0.8, label="measured")
        ax.plot(time, (before[name] - offset) * scale, color="tab:blue", ls="--", lw=1.0,
                label="before fit")
        ax.plot(time, (after[name] - offset) * scale, color="tab:red", lw=1.0, label="fitted")
        ax.set_ylabel(f"{name} ({unit})")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title)
    _save(fig, path)


def ringing(time: np.ndarray, signal: np.ndarray, path: Path, *, title: str = "",
            text: str = "") -> None:
    """The free oscillation of the load pressure after a valve pulse (bar)."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    ax.plot(time * 1e3, signal * 1e-5, lw=1.0)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("p_A - p_B (bar)")
    ax.grid(True, alpha=0.3)
    if text:
        ax.text(0.98, 0.95, text, transform=ax.transAxes, ha="right", va="top", fontsize=8,
                family="monospace", bbox=dict(facecolor="white", alpha=0.8))
    if title:
        ax.set_title(title)
    _save(fig, path)


def volume_orifice(t: np.ndarray, p_numeric: np.ndarray, p_analytic: np.ndarray, tau: float,
                   fr: Any, asymptote: tuple[np.ndarray, np.ndarray], path: Path) -> None:
    """Step response (with the 63.2 % point at tau) and Bode of the volume-orifice system."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    ax = axes[0]
    ax.plot(t * 1e3, p_numeric * 1e-5, lw=2.0, label="continuity equation (numeric)")
    ax.plot(t * 1e3, p_analytic * 1e-5, "k:", lw=1.5, label="R q (1 - exp(-t/tau))")
    final = p_analytic[-1] if math.isfinite(p_analytic[-1]) else 0.0
    ax.plot([tau * 1e3], [0.632 * final * 1e-5], "ro", label=f"tau = {tau * 1e3:.4g} ms")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("pressure (bar)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax = axes[1]
    w = 2.0 * math.pi * fr.frequency
    ax.semilogx(w, fr.magnitude_db, lw=2.0, label="|p/q| (dB re 1 Pa s/m^3)")
    ax.semilogx(asymptote[0], asymptote[1], "--", color="tab:gray",
                label="asymptotes (-20 dB/decade)")
    ax.axvline(1.0 / tau, color="tab:red", lw=0.8)
    ax.set_xlabel("angular frequency (rad/s)")
    ax.set_ylabel("gain (dB)")
    ax.grid(True, which="both", alpha=0.3)
    ax2 = ax.twinx()
    ax2.semilogx(w, fr.phase_deg, color="tab:orange", lw=1.0)
    ax2.set_ylabel("phase (deg)", color="tab:orange")
    ax.legend(loc="lower left", fontsize=8)
    _save(fig, path)
