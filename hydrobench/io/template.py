"""What a measurement file holds (``inspect``) and a starting mapping written from it."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping as MappingABC
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.loader import dump_yaml, parse_yaml
from hydrobench.config.units import UnitError, kind_of, to_si
from hydrobench.io import topics as T
from hydrobench.io.bag_import import bag_files, bag_topics, joint_arrays_present
from hydrobench.io.csv_reader import read_csv
from hydrobench.io.mapping import _DISPLAY, SIGNALS, Mapping
from hydrobench.io.mat_reader import read_mat
from hydrobench.io.mcap_scan import FLOAT32
from hydrobench.io.measurement import detect_format


def inspect(path: str | os.PathLike[str], fmt: str = 'auto', mapping: Mapping | None = None
            ) -> dict[str, Any]:
    """What a file holds, for templates and listings: format, columns, time, dialect."""
    p = Path(path)
    fmt = detect_format(p, fmt)
    if fmt == 'bag':
        files, _, storage = bag_files(p)
        topics = bag_topics(files, storage, p)
        columns = []
        for topic, msgtype in sorted(topics.items()):
            if msgtype in (T.FLOAT64, FLOAT32):
                columns.append(ColumnInfo(topic, topic=topic, field='data', msgtype=msgtype))
            elif msgtype == T.FLUID_PRESSURE:
                columns.append(ColumnInfo(topic, topic=topic, msgtype=msgtype))
            elif msgtype == T.JOINT_STATE:
                for f in joint_arrays_present(files, storage, topic):
                    columns.append(ColumnInfo(f, topic=topic, field=f, msgtype=msgtype))
            elif topic not in (T.CLOCK_TOPIC.name, T.DIAGNOSTICS.name, '/rosout',
                               '/parameter_events'):
                columns.append(ColumnInfo(topic, topic=topic, msgtype=msgtype))
        act = 'motor' if T.MOTOR_JOINT_STATE.name in topics and \
            T.CYLINDER_JOINT_STATE.name not in topics else 'cylinder'
        return {'format': 'bag', 'columns': columns, 'time': None, 'layout': 'shared',
                'dialect': None, 'actuator': act, 'notes': []}
    table = read_csv(p, mapping) if fmt == 'csv' else read_mat(p)
    columns = []
    for i, (name, unit) in enumerate(zip(table.names, table.units, strict=True)):
        col = table.columns[i]
        finite = col[np.isfinite(col)]
        columns.append(ColumnInfo(name or f'column {i + 1}', index=i + 1, unit=unit,
                                  first=float(finite[0]) if len(finite) else None))
    time_like = [i for i, c in enumerate(columns) if is_time_name(c.name)]
    layout = 'shared'
    time = None
    even = len(columns) >= 4 and len(columns) % 2 == 0
    unnamed_values = even and all(not table.names[i] for i in range(1, len(columns), 2)) and \
        all(table.names[i] for i in range(0, len(columns), 2))
    if fmt == 'csv' and even and (unnamed_values or (
            all(i % 2 == 0 for i in time_like) and len(time_like) == len(columns) // 2)):
        layout = 'pairs'
    elif time_like:
        time = columns[time_like[0]]
    elif columns and _increasing(table.columns[0]) and guess_signal(columns[0].name) is None:
        time = columns[0]
    marked = []
    for i, c in enumerate(columns):
        is_time = (layout == 'pairs' and i % 2 == 0) or (time is not None and c is time)
        name = c.name
        if layout == 'pairs' and i % 2 == 1 and (not table.names[i] or (
                guess_signal(name) is None and guess_signal(columns[i - 1].name))):
            name = columns[i - 1].name
        marked.append(ColumnInfo(name, index=c.index, unit=c.unit, is_time=is_time,
                                 first=c.first))
    if layout == 'pairs':
        firsts = [c.first for c in marked if c.is_time and c.first is not None]
        time = ColumnInfo('time', unit=marked[0].unit, is_time=True,
                          first=min(firsts) if firsts else None)
    return {'format': fmt, 'columns': marked, 'time': time, 'layout': layout,
            'dialect': table.dialect or None, 'actuator': 'cylinder', 'notes': table.notes}


def _increasing(col: np.ndarray) -> bool:
    finite = col[np.isfinite(col)]
    return len(finite) > 2 and bool((np.diff(finite) > 0).all())


def mapping_template(path: str | os.PathLike[str], fmt: str = 'auto') -> str:
    """A starting mapping (YAML text) for the file at ``path``."""
    info = inspect(path, fmt)
    return template(os.fspath(path), info['format'], info['columns'], time=info['time'],
                    layout=info['layout'], dialect=info['dialect'], actuator=info['actuator'],
                    notes=info['notes'])


# ---- templates -------------------------------------------------------------------------

@dataclass(frozen=True)
class ColumnInfo:
    """One column, variable or topic field found in a file, for templates and listings."""

    name: str
    index: int | None = None
    unit: str | None = None
    is_time: bool = False
    topic: str | None = None
    field: str | None = None
    msgtype: str | None = None
    first: float | None = None


_NAME_HINTS = {
    'command': ('u', 'uv', 'command', 'cmd', 'valvecommand', 'uvalve', 'valve', 'ucmd', 'uref',
                'voltage', 'input', 'control', 'ctrl'),
    'spool': ('spool', 'lvdt', 'xv', 'spoolposition', 'uspool'),
    'p_a': ('pa', 'p1', 'pressurea', 'pchambera', 'pa1'),
    'p_b': ('pb', 'p2', 'pressureb', 'pchamberb'),
    'p_supply': ('ps', 'psupply', 'pp', 'ppump', 'supply', 'pressuresupply', 'pressurep'),
    'p_tank': ('pt', 'ptank', 'tank', 'pr', 'preturn', 'pressuretank'),
    'position': ('x', 'pos', 'position', 'xp', 'stroke', 'xcyl', 'rodposition', 'angle',
                 'theta', 'phi'),
    'velocity': ('v', 'vel', 'velocity', 'xdot', 'speed', 'omega', 'w', 'n', 'vp'),
    'effort': ('f', 'force', 'load', 'torque', 'fload', 'effort'),
    'q_a': ('qa', 'flowa'),
    'q_b': ('qb', 'flowb'),
    'q_supply': ('qp', 'qs', 'qsupply', 'qpump', 'flowsupply', 'flow'),
    'q_tank': ('qt', 'qtank', 'flowtank'),
    'setpoint': ('setpoint', 'ref', 'r', 'xref', 'xr', 'sp', 'xset', 'target'),
}
_HINT_TABLE = {alias: name for name, aliases in _NAME_HINTS.items() for alias in aliases}
_TIME_NAMES = ('t', 'time', 'zeit', 'times', 'tout', 'timestamp', 'sec', 'seconds', 's', 'x')


def _norm(name: str) -> str:
    """Column name without unit, punctuation and case: 'p_A [bar]' -> 'pa'."""
    name = re.sub(r'[\[(].*?[\])]', '', name)
    name = name.rstrip('/').rsplit('/', 1)[-1].rsplit('.', 1)[-1]
    return re.sub(r'[^0-9a-z]', '', name.lower())


def guess_signal(name: str) -> str | None:
    """The bench signal a column name suggests ('p_A [bar]' -> 'p_a'), or None."""
    return _HINT_TABLE.get(_norm(name))


def is_time_name(name: str) -> bool:
    """Whether a column name reads as a time axis."""
    return _norm(name) in _TIME_NAMES[:-2]


def _unit_ok(unit: str | None, kinds: Sequence[str]) -> bool:
    if not unit:
        return False
    try:
        return kind_of(unit) in kinds
    except UnitError:
        return False


def template(file: str, fmt: str, columns: Sequence[ColumnInfo], *,
             time: ColumnInfo | None = None, layout: str = 'shared',
             dialect: MappingABC[str, Any] | None = None, actuator: str = 'cylinder',
             notes: Sequence[str] = ()) -> str:
    """A starting mapping (YAML text) for ``file`` from the columns found in it.

    Columns whose names suggest a bench signal are mapped (with a '?' where the unit is
    unknown, so the mapping fails loudly until it is filled in); the rest are listed as
    comments, to be mapped or ignored.
    """
    out = [f'# hydrobench mapping for {os.path.basename(file)} (generated; check every line)',
           f'format: {fmt}', f'actuator: {actuator}',
           'atmospheric_pressure: 1.01325 bar   # added to gauge pressures']
    out += [f'# {n}' for n in notes]
    if fmt != 'bag':
        out.append('time:')
        if layout == 'pairs':
            out.append('  layout: pairs        # each value column follows its own time column')
        elif time is not None:
            out.append(f'  column: {_yaml_str(time.name)}')
        else:
            out.append('  rate: 1 kHz          # no time column found: give the sample rate')
        unit = time.unit if time is not None and _unit_ok(time.unit, ('time',)) else 's'
        out.append(f'  unit: {unit}')
        first = time.first if time is not None else None
        if first is not None and first < 0:
            shift = -first * to_si(1.0, 'time', unit)
            out.append(f'  offset: {shift:.9g} s    # the file starts at {first:g} {unit}; '
                       'bag times must not be negative')
        else:
            out.append('  offset: 0 s')
        if dialect:
            out.append('csv:')
            for key, value in dialect.items():
                out.append(f'  {key}: {_yaml_str(value)}')
    out.append('signals:')
    entries: dict[str, list[str]] = {}
    unmapped: list[ColumnInfo] = []
    for col in columns:
        if col.is_time:
            continue
        name = _bench_name_of(col, actuator)
        if name is None or name in entries:
            unmapped.append(col)
            continue
        sig = SIGNALS[name]
        kinds = sig.kinds(actuator)
        lines = entries[name] = [f'  {name}:']
        if col.topic is not None:
            lines.append(f'    topic: {col.topic}')
            if col.field:
                lines.append(f'    field: {_yaml_str(col.field)}')
            if col.msgtype == T.FLUID_PRESSURE or not sig.is_pressure:
                if sig.is_pressure:
                    lines.append('    pressure: absolute   # FluidPressure is absolute Pa')
                continue
        else:
            lines.append(f'    column: {_yaml_str(col.name)}')
            if col.index is not None and layout == 'pairs':
                lines.append(f'    # column {col.index} of the file')
        unit = col.unit if _unit_ok(col.unit, kinds) else '?'
        lines.append(f'    unit: {_yaml_str(unit)}' + ('' if unit != '?' else
                     f'               # fill in, e.g. {_DISPLAY[kinds[0]][0]}'))
        if sig.is_pressure:
            lines.append('    pressure: gauge      # or absolute')
    for name in SIGNALS:
        out += entries.get(name, [])
    used = entries
    if not used:
        out.append('  {}                     # nothing recognised: map columns by hand')
    if unmapped:
        out.append('# Found but not mapped (import lists them): map them under signals, or')
        out.append('# uncomment ignore and the lines of those to leave out.')
        out.append('# ignore:')
        for col in unmapped:
            label = col.topic or col.name
            what = ' '.join(x for x in (col.msgtype, f'[{col.unit}]' if col.unit else '') if x)
            out.append(f'#   - {_yaml_str(label)}' + (f'    # {what}' if what else ''))
    text = '\n'.join(out) + '\n'
    parse_yaml(text, f'template for {file}')
    return text


def _bench_name_of(col: ColumnInfo, actuator: str) -> str | None:
    """The bench signal of a column: by bench topic, else by its name."""
    if col.topic is not None:
        for sig in SIGNALS.values():
            if sig.topic_for(actuator) == col.topic and (sig.field or None) == (
                    col.field if sig.field else None):
                return sig.name
    return guess_signal(col.name)


def _yaml_str(value: Any) -> str:
    """A scalar as YAML flow text (quoted when needed)."""
    return dump_yaml(value, flow=True, width=1000).strip().removesuffix(
        '\n...').removesuffix(' ...')
