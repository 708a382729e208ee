"""Output of ``hydrobench compare``: terminal table, plots and a Markdown report.

Values are shown as the course does: pressures in bar gauge, rod positions in mm, flows in
l/min. Plots put the reference and the candidate of each signal on one axis and their
residual (candidate - reference) on a smaller one beneath; PNG or SVG by the file suffix.
Long records are drawn min/max-decimated (every extreme kept), so a 10-minute 1 kHz run
plots in about a second.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hydrobench.analysis.compare import Comparison, Metrics
from hydrobench.io.mapping import SIGNALS, display_unit
from hydrobench.model.errors import HydrobenchError

__all__ = ['ReportError', 'metrics_rows', 'plot_comparison', 'table', 'write_report']

PLOT_SUFFIXES = ('.png', '.svg')


class ReportError(HydrobenchError):
    """A plot or report cannot be written (bad suffix, unwritable path)."""


def _display(name: str, values: np.ndarray, actuator: str, p_atm: float,
             absolute: bool) -> np.ndarray:
    """Values of ``name`` in its display unit (pressures gauge when ``absolute``)."""
    _, factor, gauge = display_unit(name, actuator)
    if gauge and absolute:
        return (values - p_atm) / factor
    return values / factor


def metrics_rows(comparison: Comparison, actuator: str = 'cylinder'
                 ) -> list[tuple[str, ...]]:
    """Rows of the metrics table in display units: header first."""
    rows: list[tuple[str, ...]] = [('signal', 'unit', 'RMSE', 'NRMSE %', 'max error', 'at s',
                                    'fit %', 'mean off.', 'steady off.', 'delay ms')]
    for name, m in comparison.metrics.items():
        unit, factor, _ = display_unit(name, actuator)
        rows.append((name, unit, _num(m.rmse / factor), _num(100 * m.nrmse, 3),
                     _num(m.max_error / factor), _num(m.max_error_time, 6),
                     _num(m.fit_percent, 4), _num(m.mean_offset / factor),
                     _num(m.steady_state_offset / factor), _fixed(1e3 * m.delay, 3)))
    return rows


def _fixed(value: float, decimals: int) -> str:
    """``value`` with fixed decimals ('n/a' if undefined, never '-0.000')."""
    if not math.isfinite(value):
        return 'n/a'
    text = f'{value:.{decimals}f}'
    return text[1:] if text.startswith('-') and not text.strip('-0.') else text


def _num(value: float, digits: int = 4) -> str:
    if not math.isfinite(value):
        return 'n/a'
    return f'{value:.{digits}g}'


def table(comparison: Comparison, actuator: str = 'cylinder',
          max_nrmse: float | None = None) -> str:
    """The metrics as an aligned text table, failing signals marked."""
    rows = metrics_rows(comparison, actuator)
    failed = set(comparison.failures(max_nrmse))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for k, row in enumerate(rows):
        cells = [row[0].ljust(widths[0]), row[1].ljust(widths[1])]
        cells += [c.rjust(w) for c, w in zip(row[2:], widths[2:], strict=True)]
        mark = '  FAIL' if k and row[0] in failed else ''
        lines.append('  '.join(cells) + mark)
        if k == 0:
            lines.append('  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def _decimate(t: np.ndarray, ys: Sequence[np.ndarray], bins: int = 2000
              ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Every bin's first, min, max and last sample, for all ``ys`` on the same times."""
    n = len(t)
    if n <= 4 * bins:
        return t, list(ys)
    edges = np.linspace(0, n, bins + 1).astype(np.int64)
    keep = [edges[:-1], edges[1:] - 1]
    for y in ys:
        for reduce in (np.minimum, np.maximum):
            best = reduce.reduceat(y, edges[:-1])
            where = np.flatnonzero(np.repeat(best, np.diff(edges)) == y)
            bin_of = np.searchsorted(edges, where, side='right') - 1
            first = np.unique(bin_of, return_index=True)[1]
            keep.append(where[first])
    idx = np.unique(np.concatenate(keep))
    return t[idx], [y[idx] for y in ys]


def plot_comparison(comparison: Comparison, path: str | os.PathLike[str], *,
                    reference_label: str = 'reference', candidate_label: str = 'candidate',
                    actuator: str = 'cylinder', p_atm: float = 101325.0,
                    title: str = '') -> Path:
    """Write the measured-vs-simulated figure (one panel and its residual per signal)."""
    out = Path(path)
    if out.suffix.lower() not in PLOT_SUFFIXES:
        raise ReportError(f'{out}: plots are written as .png or .svg, not {out.suffix!r}')
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    names = list(comparison.metrics)
    fig, axes = plt.subplots(
        2 * len(names), 1, sharex=True, figsize=(9, 2.9 * len(names) + 0.8),
        gridspec_kw={'height_ratios': [3, 1] * len(names)}, squeeze=False)
    t = comparison.time
    for k, name in enumerate(names):
        ax, res = axes[2 * k, 0], axes[2 * k + 1, 0]
        unit, _, gauge = display_unit(name, actuator)
        y = _display(name, comparison.reference[name], actuator, p_atm, True)
        yhat = _display(name, comparison.candidate[name], actuator, p_atm, True)
        td, (yd, yhd, ed) = _decimate(t, [y, yhat, yhat - y])
        ax.plot(td, yd, color='black', lw=1.0, label=reference_label)
        ax.plot(td, yhd, color='tab:red', lw=1.0, ls='--', label=candidate_label)
        label = f'{name} ({unit}{" gauge" if gauge else ""})'
        ax.set_ylabel(label)
        m: Metrics = comparison.metrics[name]
        ax.set_title(f'{SIGNALS[name].description if name in SIGNALS else name}: '
                     f'NRMSE {_num(100 * m.nrmse, 3)} %, fit {_num(m.fit_percent, 4)} %',
                     fontsize=9, loc='left')
        ax.legend(loc='best', fontsize=8)
        res.plot(td, ed, color='tab:blue', lw=0.8)
        res.axhline(0.0, color='grey', lw=0.5)
        res.set_ylabel(f'residual ({unit})', fontsize=8)
        for a in (ax, res):
            a.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel('time (s, reference clock)')
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=100)
    except OSError as err:
        raise ReportError(f'cannot write {out}: {err.strerror or err}') from err
    finally:
        plt.close(fig)
    return out


def write_report(comparison: Comparison, path: str | os.PathLike[str], *,
                 reference: str, candidate: str, plots: Sequence[str | os.PathLike[str]] = (),
                 actuator: str = 'cylinder', max_nrmse: float | None = None,
                 notes: Sequence[str] = ()) -> Path:
    """Write the Markdown report: inputs, alignment, grid, metrics table, linked plots."""
    out = Path(path)
    a = comparison.alignment
    how = {'event': f'first step of {a.signal}', 'xcorr': f'cross-correlation of {a.signal}',
           'none': 'none (clocks as recorded)'}[a.method]
    lines = [
        '# Comparison', '',
        f'- reference: `{reference}`',
        f'- candidate: `{candidate}`',
        f'- alignment: {how}; offset applied to the candidate: {a.offset:.9g} s',
    ]
    if a.reference_event is not None:
        lines.append(f'- event at {a.reference_event:.9g} s (reference), '
                     f'{a.candidate_event:.9g} s (candidate)')
    lines.append(f'- common grid: {len(comparison.time)} samples every '
                 f'{1e3 * comparison.dt:.6g} ms, {comparison.time[0]:.6g} .. '
                 f'{comparison.time[-1]:.6g} s (reference clock)')
    failed = comparison.failures(max_nrmse)
    if max_nrmse is not None:
        verdict = 'FAIL: ' + ', '.join(failed) if failed else 'pass'
        lines.append(f'- limit: NRMSE {100 * max_nrmse:.6g} % — {verdict}')
    lines += ['', '## Metrics', '',
              'Errors are candidate − reference in the unit shown (pressures bar, positions mm);'
              ' NRMSE is by the range of the reference, delay > 0 when the candidate lags.', '']
    rows = metrics_rows(comparison, actuator)
    lines.append('| ' + ' | '.join(rows[0]) + ' |')
    lines.append('|' + '|'.join(['---'] * 2 + ['---:'] * (len(rows[0]) - 2)) + '|')
    for row in rows[1:]:
        mark = ' **FAIL**' if row[0] in failed else ''
        lines.append('| ' + ' | '.join((row[0] + mark, *row[1:])) + ' |')
    all_notes = list(comparison.notes) + list(notes)
    if all_notes:
        lines += ['', '## Notes', ''] + [f'- {n}' for n in all_notes]
    if plots:
        lines += ['', '## Plots', '']
        for p in plots:
            rel = os.path.relpath(Path(p).resolve(), out.resolve().parent)
            rel = rel.replace(os.sep, '/')
            if Path(p).suffix.lower() == '.png':
                lines.append(f'![measured against simulated]({rel})')
                lines.append('')
            lines.append(f'- [{Path(p).name}]({rel})')
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    except OSError as err:
        raise ReportError(f'cannot write {out}: {err.strerror or err}') from err
    return out
