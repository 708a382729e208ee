"""Columns of a CSV export or .mat file mapped to bench signals (shared by both readers)."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.units import UnitError, kind_of
from hydrobench.io.mapping import Mapping
from hydrobench.io.measurement import (
    MeasuredRun,
    MeasurementError,
    Series,
    listing,
    shift_times,
)


@dataclass
class Table:
    """Columns of a file: names, values by column, unit hints; ``where`` locates a row."""

    path: Path
    format: str
    names: list[str]
    columns: list[np.ndarray]
    units: list[str | None]
    where: Callable[[int], str]
    dialect: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    opaque: dict[str, str] = field(default_factory=dict)


def _resolve(table: Table, name: str | None, index: int | None, key: str, mfile: str,
             pairs: bool = False) -> int:
    """0-based column of a (name, 1-based index) reference; MeasurementError if absent."""
    path = table.path
    if name is None and index is not None:
        if table.format == 'mat':
            raise MeasurementError(f'{mfile}: {key}: a .mat file needs column (the variable); '
                                   'index picks a column of a matrix variable')
        if not 1 <= index <= len(table.names):
            raise MeasurementError(f'{path}: has {len(table.names)} columns; {mfile}: {key} '
                                   f'asks for column {index}')
        return index - 1
    assert name is not None
    if table.format == 'mat':
        match = re.fullmatch(r'(.+)\(\s*:\s*,\s*(\d+)\s*\)', name)
        if match:
            name, index = match.group(1), int(match.group(2))
        if name in table.opaque:
            raise MeasurementError(f'{path}: variable {name!r} is a {table.opaque[name]}, not '
                                   'numbers; save it as numeric arrays or a struct')
        label = name if index is None else f'{name}(:,{index})'
        if label in table.names:
            return table.names.index(label)
        if index is not None and f'{name}(:,1)' in table.names:
            cols = sum(1 for n in table.names if n.startswith(f'{name}(:,'))
            raise MeasurementError(f'{path}: {name} has {cols} columns; {mfile}: {key} asks '
                                   f'for column {index}')
        if index is not None and name in table.names:
            raise MeasurementError(f'{path}: {name} is a vector; {mfile}: {key} gives index '
                                   f'{index}, which only applies to matrices')
        if f'{name}(:,1)' in table.names:
            raise MeasurementError(f'{path}: {name} is a matrix: give index (its column '
                                   f'number) in {mfile}: {key}')
        raise MeasurementError(f'{path}: no numeric variable {name!r} ({mfile}: {key}); the '
                               f'file holds: {listing(table.names)}')
    hits = [i for i, n in enumerate(table.names) if n == name]
    if not hits:
        hits = [i for i, n in enumerate(table.names) if _bare(n) == name]
    if not hits:
        hits = [i for i, n in enumerate(table.names) if _bare(n).lower() == name.lower()]
    if index is not None:
        hits = [i for i in hits if i == index - 1]
    if not hits:
        raise MeasurementError(f'{path}: no column {name!r} ({mfile}: {key}); columns: '
                               f'{listing(table.names)}')
    if len(hits) > 1 and not pairs:
        numbers = ', '.join(str(i + 1) for i in hits)
        raise MeasurementError(f'{path}: column name {name!r} appears {len(hits)} times '
                               f'(columns {numbers}): add index to {mfile}: {key}')
    return hits[0]


def _bare(name: str) -> str:
    """Header text without a unit suffix: 'pA [bar]' -> 'pA'."""
    return re.sub(r'\s*([\[(].*?[\])]|/\s*\S+|\bin\s+\S+)\s*$', '', name).strip()


def unit_hint(name: str) -> str | None:
    """Unit written in a header cell ('pA [bar]', 'pA (bar)', 'pA/bar'), if it is one."""
    match = re.search(r'[\[(]\s*([^\])]+?)\s*[\])]\s*$', name) or re.search(
        r'/\s*(\S+)\s*$', name)
    if match is None:
        return None
    try:
        kind_of(match.group(1))
    except UnitError:
        return None
    return match.group(1)


def run_from_table(table: Table, m: Mapping, actuator: str | None) -> MeasuredRun:
    """Apply a mapping to the columns of a file."""
    pairs = m.time.layout == 'pairs'
    if pairs and table.format != 'csv':
        raise MeasurementError(f'{m.file}: time.layout pairs applies to CSV exports; in a '
                               '.mat file give each signal its time_column')
    used: set[int] = set()
    shared: int | None = None
    if m.time.column is not None or m.time.index is not None:
        shared = _resolve(table, m.time.column, m.time.index, 'time', m.file)
        used.add(shared)
    signals: dict[str, Series] = {}
    notes = list(table.notes)
    time_of: dict[int, np.ndarray] = {}
    for name, sig in m.signals.items():
        key = f'signals.{name}'
        col = _resolve(table, sig.column, sig.index, key, m.file, pairs)
        tcol: int | None
        if sig.time_column is not None or sig.time_index is not None:
            tcol = _resolve(table, sig.time_column, sig.time_index, f'{key}.time_column',
                            m.file)
        elif pairs:
            tcol, col = 2 * (col // 2), 2 * (col // 2) + 1
            if col >= len(table.names):
                raise MeasurementError(f'{table.path}: column {tcol + 1} ({name}) has no value '
                                       'column after it, as time.layout pairs expects')
        else:
            tcol = shared
        if tcol == col:
            raise MeasurementError(f'{m.file}: {key}: the signal and its time are the same '
                                   f'column ({table.names[col]!r})')
        used.add(col)
        values = table.columns[col]
        if tcol is None:
            if m.time.rate is None:
                raise MeasurementError(
                    f'{m.file}: say where the time is: time.column (a shared time column), '
                    'time.layout: pairs (scope export), a time_column per signal, or '
                    'time.rate (samples at a fixed rate)')
            times = np.arange(len(values), dtype=np.float64) / m.time.rate
        else:
            used.add(tcol)
            if tcol not in time_of:
                time_of[tcol] = table.columns[tcol] * m.time.factor
            times = time_of[tcol]
            if len(times) != len(values):
                raise MeasurementError(f'{table.path}: {sig.source} has {len(values)} samples '
                                       f'but its time {table.names[tcol]!r} has {len(times)}')
        keep = ~(np.isnan(times) | np.isnan(values))
        if not keep.all():
            dropped = int((~keep).sum())
            if dropped < len(keep) and not pairs:
                notes.append(f'{name}: {dropped} empty cell(s) skipped')
            times, values = times[keep], values[keep]
        if len(times) == 0:
            raise MeasurementError(f'{table.path}: {sig.source} ({name}) holds no numbers')
        if len(times) > 1:
            back = np.flatnonzero(np.diff(times) < 0)
            if len(back):
                row = int(np.flatnonzero(keep)[back[0] + 1])
                raise MeasurementError(
                    f'{table.path}: time of {name} goes backwards at {table.where(row)} '
                    f'({times[back[0] + 1]:g} s after {times[back[0]]:g} s)')
        signals[name] = Series(times, sig.convert(values, m.p_atm), sig.source)
    shift_times(signals, m)
    unmapped = _unmapped(table, used, set(m.ignore), pairs)
    run = MeasuredRun(path=str(table.path), format=table.format,
                      actuator=actuator or m.actuator or 'cylinder', signals=signals,
                      unmapped=unmapped, notes=notes, p_atm=m.p_atm)
    return run


def _unmapped(table: Table, used: set[int], ignored: set[str], pairs: bool) -> list[str]:
    """Names of the columns neither mapped, nor a time column, nor in ``ignore``.

    With paired time columns a pair counts as one column, named by its value column.
    """
    names = table.names
    handled = set(used)
    handled |= {i for i, n in enumerate(names)
                if n in ignored or _bare(n) in ignored or str(i + 1) in ignored
                or (not n and np.isnan(table.columns[i]).all())}
    out = []
    for i, n in enumerate(names):
        if pairs:
            if i % 2 or i + 1 >= len(names):
                continue
            if {i, i + 1} & handled:
                continue
            label = names[i + 1] or n
            out.append(label or f'column {i + 2}')
        elif i not in handled:
            out.append(n or f'column {i + 1}')
    return out
