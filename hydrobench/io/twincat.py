"""The header block of a TwinCAT 3 Scope View CSV export.

Scope View writes (delimiter and decimal mark as chosen in the export dialog)::

    Name;crane_lowering;
    File;C:\\...\\crane_lowering.csv;
    Starttime of export;133590294152501234;Mittwoch, 1. Mai 2024;10:30:15.250
    Endtime of export;...
    <blank>
    <blank>
    Name;fPresSupply_bar;Name;fPres2A_bar;...        one time column called Name per channel
    SymbolComment;;SymbolComment;;...                  then one row per channel property,
    Data-Type;REAL32;Data-Type;REAL32;...              its key repeated before every channel
    SampleTime[ms];10;SampleTime[ms];10;...
    ... VariableSize, SymbolBased, IndexGroup, IndexOffset, SymbolName, NetID, Port,
    ... Offset, ScaleFactor, BitMask, Unit ("bar (Pressure)", "(None)"), Unit ScaleFactor,
    ... Unit Offset
    <blank>
    0;180,01;0;0,5;...                                 time (ms since the start) and value
    EOF                                                with "Include EOF-Tag"

The times are milliseconds since the first sample of the export, or FILETIME ticks with
"Full Timestamp". With "Timelines: For each sampletime" channels of one sample time share
their ``Name`` column, and rows end early once the slower channels have no more samples.
``Starttime of export`` is FILETIME: 100 ns ticks since 1601-01-01 UTC.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from hydrobench.config.units import UnitError, kind_of

__all__ = ['ScopeHeader', 'scope_header', 'unit_cell']

_PROPERTIES = frozenset((
    'SymbolComment', 'Data-Type', 'SampleTime[ms]', 'VariableSize', 'SymbolBased',
    'IndexGroup', 'IndexOffset', 'SymbolName', 'NetID', 'Port', 'Offset', 'ScaleFactor',
    'BitMask', 'Unit', 'Unit ScaleFactor', 'Unit Offset', 'Comment', 'Color'))
TIME_NAME = 'Name'
"""What Scope View calls every time column."""


@dataclass(frozen=True)
class ScopeHeader:
    """What the header block says: where the channel rows are and what they hold."""

    names_line: int
    units_line: int | None
    last_line: int
    ncols: int
    start_ticks: int | None
    time_columns: tuple[int, ...]
    sample_ms: tuple[float | None, ...]


def unit_cell(text: str) -> str | None:
    """The unit of a units-row cell: 'bar (Pressure)' -> 'bar', '[bar]' -> 'bar',
    '(None)' and '' -> None; other text as it is."""
    text = text.strip()
    match = re.fullmatch(r'([^\s(\[]+)\s*\(\s*[A-Za-z ]+\)', text)
    if match is not None:
        try:
            kind_of(match.group(1))
            return match.group(1)
        except UnitError:
            pass
    text = text.strip('[]() ')
    return None if text in ('', 'None', '-') else text


def _number(cell: str) -> float | None:
    try:
        return float(cell.replace(',', '.'))
    except ValueError:
        return None


def scope_header(rows: list[tuple[int, list[str]]]) -> ScopeHeader | None:
    """The Scope View header among the header ``rows`` ((0-based line, cells) before the
    data), or None when they are not one.

    The channel row is a row starting with ``Name`` followed by channel property rows
    (SymbolComment, Data-Type, SampleTime[ms], ...): at least two of them, or one and the
    ``Starttime of export`` line.
    """
    start: int | None = None
    for _, cells in rows:
        if cells and cells[0] == 'Starttime of export' and len(cells) > 1:
            ticks = cells[1].strip()
            if ticks.isdigit():
                start = int(ticks)
    for k, (line, cells) in enumerate(rows):
        if not cells or cells[0] != TIME_NAME or len(cells) < 2:
            continue
        props = []
        for other_line, other in rows[k + 1:]:
            if not other or other[0] not in _PROPERTIES:
                break
            props.append((other_line, other))
        if len(props) < 2 and not (props and start is not None):
            continue
        while cells and not cells[-1]:
            cells = cells[:-1]
        times = tuple(j for j, c in enumerate(cells) if c == TIME_NAME)
        by_key = {other[0]: (other_line, other) for other_line, other in props}
        sample: list[float | None] = [None] * len(cells)
        if 'SampleTime[ms]' in by_key:
            row = by_key['SampleTime[ms]'][1]
            sample = [_number(row[j]) if j < len(row) and j not in times else None
                      for j in range(len(cells))]
        return ScopeHeader(names_line=line,
                           units_line=by_key['Unit'][0] if 'Unit' in by_key else None,
                           last_line=props[-1][0] if props else line, ncols=len(cells),
                           start_ticks=start, time_columns=times, sample_ms=tuple(sample))
    return None
