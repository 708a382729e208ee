"""Measurement files in, a common ``MeasuredRun`` of named SI series out; and back to a bag.

Readers: CSV and text exports (delimiter, decimal mark, comment and header lines detected
or given; one shared time column or one per signal as scope exports write them), MATLAB
.mat v4/v5 (scipy.io) and v7.3 (h5py), and ROS 2 recordings (rosbag2 directories with MCAP
or sqlite3 storage, or a bare .mcap file). Every problem becomes one ``MeasurementError``
naming the file and what is wrong.

MCAP is read here chunk by chunk, without rosbags' per-message objects: the values of the
bench's message types (Float64, Float32, FluidPressure, JointState) are gathered with numpy
straight from the decompressed chunk, any other type is deserialised with rosbags from the
schema stored in the file. Memory stays at one chunk plus the requested series (16 bytes a
sample, twice that while a read completes). A truncated MCAP is read up to its last intact
chunk and the loss is reported.
"""

from __future__ import annotations

import codecs
import math
import os
import re
import struct
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.units import UnitError, kind_of
from hydrobench.io import topics as T
from hydrobench.io.mapping import (
    SIGNALS,
    ColumnInfo,
    Mapping,
    bench_mapping,
    guess_signal,
    is_time_name,
    load_mapping,
    template,
)
from hydrobench.model.errors import HydrobenchError

__all__ = [
    'BagInfo',
    'MeasuredRun',
    'MeasurementError',
    'Series',
    'bag_info',
    'detect_format',
    'inspect',
    'mapping_template',
    'read_measurement',
    'write_bag',
]

NS = 1_000_000_000


class MeasurementError(HydrobenchError):
    """A measurement file is missing, unreadable, corrupt or does not fit its mapping."""


@dataclass
class Series:
    """One signal: times (s, from the run's origin, non-decreasing) and SI values."""

    times: np.ndarray
    values: np.ndarray
    source: str = ''

    def __len__(self) -> int:
        return len(self.times)


@dataclass
class MeasuredRun:
    """Named SI series of one measurement (pressures absolute Pa), plus what was not used.

    ``origin_ns`` is the absolute time (ns) of ``times == 0``: 0 for files, the first
    message for bags, so bag times survive a round trip exactly.
    """

    path: str
    format: str
    actuator: str
    signals: dict[str, Series]
    origin_ns: int = 0
    unmapped: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    p_atm: float = 101325.0

    def series(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(times s, values SI) of every signal, for the analysis functions."""
        return {name: (s.times, s.values) for name, s in self.signals.items()}

    @property
    def start(self) -> float:
        """Earliest sample time, s from the origin."""
        return min((float(s.times[0]) for s in self.signals.values() if len(s)), default=0.0)

    @property
    def end(self) -> float:
        """Latest sample time, s from the origin."""
        return max((float(s.times[-1]) for s in self.signals.values() if len(s)), default=0.0)


# ---- format detection -------------------------------------------------------------------

_MCAP_MAGIC = b'\x89MCAP0\r\n'
_HDF5_MAGIC = b'\x89HDF\r\n\x1a\n'


def _is_bag_dir(path: Path) -> bool:
    return path.is_dir() and ((path / 'metadata.yaml').is_file() or any(path.glob('*.mcap'))
                              or any(path.glob('*.db3')))


def detect_format(path: str | os.PathLike[str], declared: str = 'auto') -> str:
    """'csv', 'mat' or 'bag' for ``path``: ``declared`` unless 'auto', else by content."""
    p = Path(path)
    if not p.exists():
        raise MeasurementError(f'{p}: file not found')
    if declared != 'auto':
        if p.is_dir() and declared != 'bag':
            raise MeasurementError(f'{p} is a directory (a bag?), but the mapping says format: '
                                   f'{declared}')
        return declared
    if p.is_dir():
        if _is_bag_dir(p):
            return 'bag'
        raise MeasurementError(f'{p}: a directory, but not a rosbag2 bag (no metadata.yaml, '
                               '.mcap or .db3 in it)')
    try:
        with p.open('rb') as fobj:
            head = fobj.read(128)
            fobj.seek(512)
            at512 = fobj.read(8)
    except OSError as err:
        raise MeasurementError(f'{p}: cannot read the file ({err.strerror or err})') from err
    if head.startswith(_MCAP_MAGIC) or p.suffix == '.mcap':
        return 'bag'
    if p.suffix == '.db3':
        return 'bag'
    if p.suffix == '.mat' or head.startswith(b'MATLAB') or at512 == _HDF5_MAGIC:
        return 'mat'
    if head.startswith(_HDF5_MAGIC):
        return 'mat'
    return 'csv'


def _mapping_of(mapping: Mapping | str | os.PathLike[str] | None) -> Mapping | None:
    if mapping is None or isinstance(mapping, Mapping):
        return mapping
    return load_mapping(mapping)


def read_measurement(path: str | os.PathLike[str],
                     mapping: Mapping | str | os.PathLike[str] | None = None, *,
                     actuator: str | None = None) -> MeasuredRun:
    """Read a CSV/text export, a .mat file or a bag into SI series named as bench signals.

    A bag needs no mapping (its bench topics are taken as they are); a file does.
    """
    m = _mapping_of(mapping)
    fmt = detect_format(path, m.format if m is not None else 'auto')
    if fmt == 'bag':
        return _read_bag_run(Path(path), m, actuator)
    if m is None:
        raise MeasurementError(
            f'{path}: a {fmt.upper()} file needs a mapping (--map); '
            f'`hydrobench import {path} --print-map` writes a template')
    if not m.signals:
        raise MeasurementError(f'{m.file}: maps no signals (add entries under signals)')
    for sig in m.signals.values():
        if sig.topic is not None:
            raise MeasurementError(f'{m.file}: signals.{sig.name} names a topic, but {path} '
                                   f'is a {fmt.upper()} file: use column')
    table = _read_csv(Path(path), m) if fmt == 'csv' else _read_mat(Path(path))
    return _run_from_table(table, m, actuator)


# ---- tables (CSV and .mat) --------------------------------------------------------------

@dataclass
class _Table:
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


def _resolve(table: _Table, name: str | None, index: int | None, key: str, mfile: str,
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
                               f'file holds: {_listing(table.names)}')
    hits = [i for i, n in enumerate(table.names) if n == name]
    if not hits:
        hits = [i for i, n in enumerate(table.names) if _bare(n) == name]
    if not hits:
        hits = [i for i, n in enumerate(table.names) if _bare(n).lower() == name.lower()]
    if index is not None:
        hits = [i for i in hits if i == index - 1]
    if not hits:
        raise MeasurementError(f'{path}: no column {name!r} ({mfile}: {key}); columns: '
                               f'{_listing(table.names)}')
    if len(hits) > 1 and not pairs:
        numbers = ', '.join(str(i + 1) for i in hits)
        raise MeasurementError(f'{path}: column name {name!r} appears {len(hits)} times '
                               f'(columns {numbers}): add index to {mfile}: {key}')
    return hits[0]


def _listing(names: Sequence[str], limit: int = 30) -> str:
    shown = ', '.join(repr(n) for n in names[:limit])
    return shown + (f' and {len(names) - limit} more' if len(names) > limit else '') or 'none'


def _bare(name: str) -> str:
    """Header text without a unit suffix: 'pA [bar]' -> 'pA'."""
    return re.sub(r'\s*([\[(].*?[\])]|/\s*\S+|\bin\s+\S+)\s*$', '', name).strip()


def _unit_hint(name: str) -> str | None:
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


def _run_from_table(table: _Table, m: Mapping, actuator: str | None) -> MeasuredRun:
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
    _shift_times(signals, m)
    unmapped = _unmapped(table, used, set(m.ignore), pairs)
    run = MeasuredRun(path=str(table.path), format=table.format,
                      actuator=actuator or m.actuator or 'cylinder', signals=signals,
                      unmapped=unmapped, notes=notes, p_atm=m.p_atm)
    return run


def _unmapped(table: _Table, used: set[int], ignored: set[str], pairs: bool) -> list[str]:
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


def _shift_times(signals: dict[str, Series], m: Mapping) -> None:
    """Apply time.start_at_zero and time.offset to every series, in place."""
    shift = m.time.offset
    if m.time.start_at_zero and signals:
        shift -= min(float(s.times[0]) for s in signals.values())
    if shift:
        shifted: dict[int, np.ndarray] = {}
        for s in signals.values():
            if id(s.times) not in shifted:
                shifted[id(s.times)] = s.times + shift
            s.times = shifted[id(s.times)]


# ---- CSV and text exports ----------------------------------------------------------------

_DELIMS = (';', '\t', ',', '|', ' ')
_COMMENTS = ('#', '%', '//')
_HEAD_LINES = 4000
_BLOCK = 1 << 16


def _decode_head(raw: bytes, encoding: str | None, path: Path) -> tuple[str, str]:
    """The head of a text file decoded, and the encoding to read the rest with."""
    if encoding is not None:
        try:
            codecs.lookup(encoding)
        except LookupError:
            raise MeasurementError(f'{path}: unknown encoding {encoding!r}') from None
        return raw.decode(encoding, errors='replace'), encoding
    decoder = codecs.getincrementaldecoder('utf-8-sig')()
    try:
        return decoder.decode(raw, final=False), 'utf-8-sig'
    except UnicodeDecodeError:
        return raw.decode('cp1252', errors='replace'), 'cp1252'


def _split(line: str, delim: str) -> list[str]:
    cells = line.split() if delim == ' ' else line.split(delim)
    return [c.strip().strip('"').strip() for c in cells]


def _number(cell: str, decimal: str) -> float | None:
    """The value of a cell (NaN if empty), None if it is not a number."""
    if not cell:
        return math.nan
    if decimal == ',':
        if '.' in cell:
            return None
        cell = cell.replace(',', '.')
    try:
        return float(cell)
    except ValueError:
        return None


def _numeric_row(cells: list[str], decimal: str) -> bool:
    values = [_number(c, decimal) for c in cells]
    return all(v is not None for v in values) and any(not math.isnan(v) for v in values)


@dataclass
class _Dialect:
    delimiter: str
    decimal: str
    ncols: int
    score: float


def _guess_dialect(sample: list[str], delimiter: str | None, decimal: str | None) -> _Dialect:
    """The delimiter and decimal mark under which most sample lines are rows of numbers."""
    best = _Dialect(delimiter or ',', decimal or '.', 0, -1.0)
    for d in (delimiter,) if delimiter else _DELIMS:
        for dec in (decimal,) if decimal else ('.', ','):
            if dec == d:
                continue
            counts: dict[int, int] = {}
            for line in sample:
                cells = _split(line, d)
                if _numeric_row(cells, dec):
                    counts[len(cells)] = counts.get(len(cells), 0) + 1
            if not counts:
                continue
            ncols, hits = max(counts.items(), key=lambda kv: (kv[1], kv[0]))
            score = hits / len(sample) + (0.5 if ncols > 1 else 0.0) + 1e-3 * min(ncols, 50)
            if score > best.score:
                best = _Dialect(d, dec, ncols, score)
    return best


def _is_units_row(cells: list[str]) -> bool:
    """Whether a header row holds only units ('s', '[bar]', '(V)') or blanks."""
    found = False
    for cell in cells:
        text = cell.strip('[]() ')
        if not text:
            continue
        try:
            kind_of(text)
        except UnitError:
            return False
        found = True
    return found


@dataclass
class _TextLayout:
    """What the head of a text file says: dialect, header rows, first data line."""

    encoding: str
    comment: tuple[str, ...]
    dialect: _Dialect
    names: list[str]
    units: list[str | None]
    data_line: int
    names_line: int | None
    units_line: int | None


def _text_layout(path: Path, m: Mapping | None) -> _TextLayout:
    """Detect (or take from the mapping) the dialect and header of a text export."""
    opts = m.csv if m is not None else None
    try:
        size = path.stat().st_size
        with path.open('rb') as fobj:
            raw = fobj.read(1 << 20)
    except OSError as err:
        raise MeasurementError(f'{path}: cannot read the file ({err.strerror or err})') from err
    if size == 0 or not raw.strip():
        raise MeasurementError(f'{path}: the file is empty')
    if raw.startswith(_MCAP_MAGIC):
        raise MeasurementError(f'{path}: an MCAP file, not text (read it as a bag)')
    if b'\x00' in raw[:4096]:
        raise MeasurementError(f'{path}: binary data, not a text export (a .mat file? give '
                               'format: mat in the mapping)')
    text, encoding = _decode_head(raw, opts.encoding if opts else None, path)
    lines = re.split(r'\r\n|\r|\n', text)
    if len(raw) == 1 << 20 and lines:
        lines.pop()
    lines = lines[:_HEAD_LINES]
    comment = (opts.comment,) if opts and opts.comment else _COMMENTS

    def is_comment(line: str) -> bool:
        return line.lstrip().startswith(comment)

    candidates = [(i, ln) for i, ln in enumerate(lines) if ln.strip() and not is_comment(ln)]
    if not candidates:
        raise MeasurementError(f'{path}: holds no data lines (only blank or comment lines)')
    sample = [ln for _, ln in candidates[-60:]]
    d = _guess_dialect(sample, opts.delimiter if opts else None, opts.decimal if opts else None)
    if d.ncols == 0:
        given = ''
        if opts and (opts.delimiter or opts.decimal):
            auto = _guess_dialect(sample, None, None)
            if auto.ncols:
                told = ' and '.join(x for x in (
                    f'delimiter {_show_delim(opts.delimiter)}' if opts.delimiter else '',
                    f'decimal {opts.decimal!r}' if opts.decimal else '') if x)
                given = (f' with {told} (given in {m.file if m else "the mapping"}); the file '
                         f'looks {_show_delim(auto.delimiter)}-separated with decimal '
                         f'{auto.decimal!r}')
        raise MeasurementError(f'{path}: found no rows of numbers{given} (line '
                               f'{candidates[-1][0] + 1}: {_clip(candidates[-1][1])})')
    data_line: int | None = None
    if opts and opts.data_row is not None:
        data_line = opts.data_row - 1
    else:
        for k, (i, ln) in enumerate(candidates):
            cells = _split(ln, d.delimiter)
            if len(cells) != d.ncols or not _numeric_row(cells, d.decimal):
                continue
            ahead = candidates[k + 1:k + 6]
            if all(_numeric_row(_split(x, d.delimiter), d.decimal) for _, x in ahead):
                data_line = i
                break
    if data_line is None:
        raise MeasurementError(f'{path}: found no block of numeric rows after the header '
                               f'(delimiter {_show_delim(d.delimiter)}, decimal {d.decimal!r})')
    header = [(i, _split(ln, d.delimiter)) for i, ln in candidates if i < data_line]
    names_line = opts.header_row - 1 if opts and opts.header_row else None
    units_line = opts.units_row - 1 if opts and opts.units_row else None
    if names_line is None and header:
        rows = [(i, c) for i, c in header if abs(len(c) - d.ncols) <= 1]
        if rows and units_line is None and _is_units_row(rows[-1][1]) and len(rows) > 1:
            units_line = rows[-1][0]
            rows = rows[:-1]
        if rows:
            names_line = rows[-1][0]
    by_line = dict(header)
    for line_no, what in ((names_line, 'header_row'), (units_line, 'units_row')):
        if line_no is not None and line_no not in by_line:
            raise MeasurementError(f'{path}: line {line_no + 1} ({what} in '
                                   f'{m.file if m else "the mapping"}) is not a header line')
    names = _fit(by_line[names_line], d.ncols) if names_line is not None else [''] * d.ncols
    units: list[str | None] = [None] * d.ncols
    if units_line is not None:
        units = [u.strip('[]() ') or None for u in _fit(by_line[units_line], d.ncols)]
    units = [u or _unit_hint(n) for u, n in zip(units, names, strict=True)]
    return _TextLayout(encoding, comment, d, names, units, data_line, names_line, units_line)


def _fit(cells: list[str], n: int) -> list[str]:
    return (cells + [''] * n)[:n]


def _show_delim(d: str) -> str:
    return {'\t': 'tab', ' ': 'whitespace'}.get(d, repr(d))


def _clip(text: str, n: int = 60) -> str:
    text = text.strip()
    return repr(text if len(text) <= n else text[:n] + '...')


def _read_csv(path: Path, m: Mapping | None) -> _Table:
    """All columns of a text export as float arrays (NaN for empty cells)."""
    lay = _text_layout(path, m)
    d = lay.dialect
    blocks: list[np.ndarray] = []
    line_numbers: list[np.ndarray] = []
    empty = re.compile(f'(?:^|(?<={re.escape(d.delimiter)}))(?={re.escape(d.delimiter)}|$)')
    with path.open('r', encoding=lay.encoding, errors='replace', newline=None) as fobj:
        for _ in range(lay.data_line):
            fobj.readline()
        number = lay.data_line
        block: list[str] = []
        numbers: list[int] = []
        for line in fobj:
            number += 1
            if not line.strip() or line.lstrip().startswith(lay.comment):
                continue
            block.append(line.rstrip('\r\n'))
            numbers.append(number)
            if len(block) >= _BLOCK:
                blocks.append(_parse_block(block, numbers, d, empty, lay, path))
                line_numbers.append(np.asarray(numbers, dtype=np.int64))
                block, numbers = [], []
        if block:
            blocks.append(_parse_block(block, numbers, d, empty, lay, path))
            line_numbers.append(np.asarray(numbers, dtype=np.int64))
    if not blocks:
        raise MeasurementError(f'{path}: no data rows after the header')
    data = np.concatenate(blocks) if len(blocks) > 1 else blocks[0]
    lines = np.concatenate(line_numbers)
    dialect = {'delimiter': {'\t': 'tab', ' ': 'space'}.get(d.delimiter, d.delimiter),
               'decimal': d.decimal, 'data_row': lay.data_line + 1}
    if lay.names_line is not None:
        dialect['header_row'] = lay.names_line + 1
    if lay.units_line is not None:
        dialect['units_row'] = lay.units_line + 1
    return _Table(path=path, format='csv', names=lay.names,
                  columns=[np.ascontiguousarray(data[:, j]) for j in range(d.ncols)],
                  units=lay.units, where=lambda row: f'line {lines[row]}', dialect=dialect)


def _parse_block(block: list[str], numbers: list[int], d: _Dialect, empty: re.Pattern[str],
                 lay: _TextLayout, path: Path) -> np.ndarray:
    """Rows of numbers of a block of data lines; MeasurementError at the first bad cell."""
    prepared = block
    if d.decimal == ',':
        prepared = [ln.replace(',', '.') for ln in prepared]
    if d.delimiter != ' ':
        prepared = [empty.sub('nan', ln) for ln in prepared]
    try:
        arr = np.loadtxt(prepared, delimiter=None if d.delimiter == ' ' else d.delimiter,
                         dtype=np.float64, ndmin=2, quotechar='"', comments=None)
    except ValueError:
        arr = None
    if arr is not None and arr.shape[1] == d.ncols:
        return arr
    rows = np.full((len(block), d.ncols), np.nan)
    for r, line in enumerate(block):
        cells = _split(line, d.delimiter)
        if len(cells) != d.ncols:
            if len(cells) < d.ncols and d.delimiter != ' ':
                cells = _fit(cells, d.ncols)
            else:
                raise MeasurementError(
                    f'{path}: line {numbers[r]} has {len(cells)} fields, the data has '
                    f'{d.ncols} (delimiter {_show_delim(d.delimiter)}): {_clip(line)}')
        for c, cell in enumerate(cells):
            value = _number(cell, d.decimal)
            if value is None:
                name = lay.names[c] if c < len(lay.names) and lay.names[c] else f'{c + 1}'
                hint = ''
                if d.decimal == '.' and ',' in cell:
                    hint = ' (decimal comma? give csv: {decimal: ","})'
                raise MeasurementError(
                    f'{path}: line {numbers[r]}, column {name!r}: {_clip(cell)} is not a '
                    f'number{hint}')
            rows[r, c] = value
    return rows


# ---- MATLAB .mat ------------------------------------------------------------------------

def _read_mat(path: Path) -> _Table:
    """Numeric variables of a .mat file (struct fields and cells flattened) as columns."""
    leaves: dict[str, np.ndarray] = {}
    opaque: dict[str, str] = {}
    try:
        import h5py

        is_h5 = h5py.is_hdf5(path)
    except OSError:
        is_h5 = False
    if path.stat().st_size == 0:
        raise MeasurementError(f'{path}: the file is empty')
    if is_h5:
        _mat73_leaves(path, leaves)
    else:
        _mat5_leaves(path, leaves, opaque)
    names: list[str] = []
    columns: list[np.ndarray] = []
    for name, arr in leaves.items():
        if arr.ndim == 1:
            names.append(name)
            columns.append(arr.astype(np.float64, copy=False))
        elif arr.ndim == 2:
            mat = arr if arr.shape[0] >= arr.shape[1] else arr.T
            for j in range(mat.shape[1]):
                names.append(f'{name}(:,{j + 1})')
                columns.append(np.ascontiguousarray(mat[:, j], dtype=np.float64))
    if not names:
        raise MeasurementError(f'{path}: holds no numeric vectors or matrices')
    return _Table(path=path, format='mat', names=names, columns=columns,
                  units=[_unit_hint(n) for n in names], where=lambda row: f'sample {row + 1}',
                  opaque=opaque)


def _mat5_leaves(path: Path, leaves: dict[str, np.ndarray], opaque: dict[str, str]) -> None:
    import scipy.io

    try:
        data = scipy.io.loadmat(path, simplify_cells=True)
    except NotImplementedError as err:
        raise MeasurementError(f'{path}: {err}') from err
    except (ValueError, TypeError, OSError, EOFError, IndexError, KeyError, AttributeError,
            struct.error, zlib.error, OverflowError, MemoryError) as err:
        raise MeasurementError(f'{path}: not a readable MATLAB file ({type(err).__name__}: '
                               f'{err})') from err
    for key, value in data.items():
        if not key.startswith('__'):
            _walk_mat5(key, value, leaves, opaque)


def _numeric(arr: np.ndarray) -> bool:
    return arr.dtype.kind in 'fiub'


def _walk_mat5(name: str, value: Any, leaves: dict[str, np.ndarray],
               opaque: dict[str, str]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _walk_mat5(f'{name}.{key}', item, leaves, opaque)
    elif (isinstance(value, np.ndarray) and value.dtype == object) or isinstance(value, list):
        items = list(np.asarray(value, dtype=object).ravel(order='F')) if isinstance(
            value, np.ndarray) else value
        for k, item in enumerate(items):
            part = f'({k + 1})' if isinstance(item, dict) else f'{{{k + 1}}}'
            _walk_mat5(f'{name}{part}', item, leaves, opaque)
    elif isinstance(value, np.ndarray) and _numeric(value):
        arr = np.squeeze(value)
        if arr.ndim in (1, 2) and arr.size > 1:
            leaves[name] = arr
    elif isinstance(value, int | float) and not isinstance(value, bool):
        return
    elif not isinstance(value, str | np.ndarray | bytes):
        opaque[name] = f'MATLAB object ({type(value).__name__})'


def _mat73_leaves(path: Path, leaves: dict[str, np.ndarray]) -> None:
    import h5py

    try:
        with h5py.File(path, 'r') as h5:
            for key in h5:
                if not key.startswith('#'):
                    _walk_h5(h5, key, h5[key], leaves)
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as err:
        raise MeasurementError(f'{path}: not a readable MATLAB v7.3 (HDF5) file '
                               f'({err})') from err


def _matlab_class(obj: Any) -> str:
    cls = obj.attrs.get('MATLAB_class', b'')
    return cls.decode() if isinstance(cls, bytes) else str(cls)


def _walk_h5(h5: Any, name: str, obj: Any, leaves: dict[str, np.ndarray]) -> None:
    import h5py

    if isinstance(obj, h5py.Group):
        if _matlab_class(obj) in ('', 'struct'):
            for key in obj:
                _walk_h5(h5, f'{name}.{key}', obj[key], leaves)
        return
    if obj.attrs.get('MATLAB_empty', 0) or _matlab_class(obj) == 'char':
        return
    if h5py.check_dtype(ref=obj.dtype) is not None:
        refs = obj[()].T.ravel(order='F')
        parent, _, fld = name.rpartition('.')
        for k, ref in enumerate(refs):
            if not ref:
                continue
            label = f'{parent}({k + 1}).{fld}' if parent else f'{name}{{{k + 1}}}'
            _walk_h5(h5, label, h5[ref], leaves)
        return
    arr = obj[()]
    if isinstance(arr, np.ndarray) and _numeric(arr):
        arr = np.squeeze(arr.T)
        if arr.ndim in (1, 2) and arr.size > 1:
            leaves[name] = arr


# ---- bags --------------------------------------------------------------------------------

@dataclass(frozen=True)
class _FieldSpec:
    """A scalar inside a message: attribute path, then an index or a joint name."""

    attrs: tuple[str, ...]
    index: int | None = None
    joint: str | None = None

    @classmethod
    def parse(cls, text: str | None, msgtype: str, where: str) -> _FieldSpec:
        if not text:
            default = {T.FLOAT64: 'data', 'std_msgs/msg/Float32': 'data',
                       T.FLUID_PRESSURE: 'fluid_pressure'}.get(msgtype)
            if default is None:
                raise MeasurementError(f'{where}: give field (which value of {msgtype})')
            text = default
        match = re.fullmatch(r'([A-Za-z_][\w.]*)(?:\[\s*([^\]]+?)\s*\])?', text)
        if match is None:
            raise MeasurementError(f'{where}: field {text!r} is not a field path such as '
                                   "'data', 'position[0]' or 'position[piston]'")
        attrs = tuple(match.group(1).split('.'))
        sub = match.group(2)
        if sub is None:
            if msgtype == T.JOINT_STATE and attrs[0] in ('position', 'velocity', 'effort'):
                return cls(attrs, index=0)
            return cls(attrs)
        if re.fullmatch(r'-?\d+', sub):
            return cls(attrs, index=int(sub))
        return cls(attrs, joint=sub.strip('\'"'))

    def text(self) -> str:
        sub = f'[{self.index}]' if self.index is not None else (
            f'[{self.joint}]' if self.joint else '')
        return '.'.join(self.attrs) + sub

    def getter(self) -> Callable[[Any], float | None]:
        """Function reading this scalar out of a deserialised message (None if absent)."""
        attrs, index, joint = self.attrs, self.index, self.joint

        def get(msg: Any) -> float | None:
            value = msg
            for a in attrs:
                value = getattr(value, a)
            if joint is not None:
                names = list(msg.name)
                if joint not in names:
                    return None
                value = value[names.index(joint)] if len(value) > names.index(joint) else None
            elif index is not None:
                value = value[index] if -len(value) <= index < len(value) else None
            return None if value is None else float(value)

        return get


@dataclass
class _Request:
    key: str
    topic: str
    spec_text: str | None
    spec: _FieldSpec | None = None
    times: list[np.ndarray] = field(default_factory=list)
    values: list[np.ndarray] = field(default_factory=list)


def _bag_files(path: Path) -> tuple[list[Path], dict[str, Any] | None, str]:
    """(storage files, parsed metadata or None, storage id) of a bag directory or file."""
    if path.is_file():
        if path.suffix == '.db3':
            return _bag_files(path.parent)
        meta = path.parent / 'metadata.yaml'
        return [path], (_metadata(meta) if meta.is_file() and len(
            list(path.parent.glob('*.mcap'))) == 1 else None), 'mcap'
    meta_path = path / 'metadata.yaml'
    meta = _metadata(meta_path) if meta_path.is_file() else None
    if meta is not None:
        try:
            files = [path / f for f in meta.get('relative_file_paths', [])]
            storage = str(meta.get('storage_identifier', 'mcap'))
        except (TypeError, AttributeError) as err:
            raise MeasurementError(f'{meta_path}: not rosbag2 metadata ({err})') from err
        missing = [f for f in files if not f.is_file()]
        if missing:
            raise MeasurementError(f'{path}: storage file {missing[0].name} listed in '
                                   'metadata.yaml is missing')
        if files:
            return files, meta, storage
    mcaps = sorted(path.glob('*.mcap'))
    if mcaps:
        return mcaps, meta, 'mcap'
    dbs = sorted(path.glob('*.db3'))
    if dbs:
        return dbs, meta, 'sqlite3'
    raise MeasurementError(f'{path}: not a bag (no .mcap or .db3 file)')


def _metadata(path: Path) -> dict[str, Any]:
    import yaml

    try:
        data = yaml.safe_load(path.read_text(encoding='utf-8'))
        info = data['rosbag2_bagfile_information']
        if not isinstance(info, dict):
            raise TypeError('rosbag2_bagfile_information is not a mapping')
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError) as err:
        raise MeasurementError(f'{path}: not rosbag2 metadata ({type(err).__name__}: '
                               f'{err})') from err
    return info


def _read_bag_run(path: Path, m: Mapping | None, actuator: str | None) -> MeasuredRun:
    """A bag's requested (or bench) topics as a MeasuredRun."""
    files, meta, storage = _bag_files(path)
    topics = _bag_topics(files, storage, path)
    if m is None:
        act = actuator or ('motor' if T.MOTOR_JOINT_STATE.name in topics and
                           T.CYLINDER_JOINT_STATE.name not in topics else 'cylinder')
        m = bench_mapping(act, list(topics))
        if not m.signals:
            raise MeasurementError(f'{path}: has none of the bench topics (topics: '
                                   f'{_listing(sorted(topics))}); give a mapping (--map)')
    else:
        act = actuator or m.actuator or 'cylinder'
        for sig in m.signals.values():
            if sig.topic is None:
                raise MeasurementError(f'{m.file}: signals.{sig.name} names a column, but '
                                       f'{path} is a bag: use topic (and field)')
    requests: list[_Request] = []
    for name, sig in m.signals.items():
        assert sig.topic is not None
        if sig.topic not in topics:
            raise MeasurementError(f'{path}: no topic {sig.topic} ({m.file}: signals.{name}); '
                                   f'topics: {_listing(sorted(topics))}')
        req = _Request(name, sig.topic, sig.field)
        req.spec = _FieldSpec.parse(sig.field, topics[sig.topic], f'{m.file}: signals.{name}')
        requests.append(req)
    notes: list[str] = []
    if storage == 'mcap':
        read = 0
        for f in files:
            scan = _McapScan(f, requests)
            scan.run()
            read += scan.messages
            if scan.truncated:
                notes.append(scan.loss_report(meta, read))
                break
    else:
        _read_rosbags(path, requests)
    signals: dict[str, Series] = {}
    firsts = [int(a.min()) for req in requests for a in req.times if len(a)]
    if not firsts:
        raise MeasurementError(f'{path}: the mapped topics hold no messages')
    origin = min(firsts)
    for req in requests:
        if not any(len(a) for a in req.times):
            if m.file == '<bench topics>':
                continue
            what = req.spec.text() if req.spec else req.spec_text
            raise MeasurementError(f'{path}: topic {req.topic} has no {what} values '
                                   f'({m.file}: signals.{req.key})')
        t = (np.concatenate(req.times) - origin) / NS
        req.times.clear()
        v = np.concatenate(req.values)
        req.values.clear()
        if len(t) > 1 and (np.diff(t) < 0).any():
            order = np.argsort(t, kind='stable')
            t, v = t[order], v[order]
        sig = m.signals[req.key]
        v = sig.convert(v, m.p_atm) if (sig.factor != 1.0 or sig.gain is not None
                                        or sig.gauge) else v
        signals[req.key] = Series(t, v, sig.source)
    _shift_times(signals, m)
    used = {sig.topic for sig in m.signals.values()}
    skip = {T.CLOCK_TOPIC.name, T.DIAGNOSTICS.name, '/rosout', '/parameter_events',
            *m.ignore}
    unmapped = [f'{t} ({topics[t]})' for t in sorted(topics) if t not in used and t not in skip]
    return MeasuredRun(path=str(path), format='bag', actuator=act, signals=signals,
                       origin_ns=origin, unmapped=unmapped, notes=notes, p_atm=m.p_atm)


def _bag_topics(files: list[Path], storage: str, path: Path) -> dict[str, str]:
    """Topic -> message type of a bag (from the MCAP channels or rosbags)."""
    if storage == 'mcap':
        topics: dict[str, str] = {}
        for f in files:
            scan = _McapScan(f, [])
            found = scan.topics()
            if not found and scan.truncated:
                raise MeasurementError(f'{f}: a damaged or truncated MCAP file with nothing '
                                       f'readable (the first bad record is at byte '
                                       f'{max(scan.intact, 8)} of {scan.size})')
            topics.update(found)
        return topics
    from rosbags.highlevel import AnyReader

    from hydrobench.io.bag import TYPESTORE

    try:
        with AnyReader([path], default_typestore=TYPESTORE) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except Exception as err:  # noqa: BLE001 - rosbags raises many types for a bad bag
        raise MeasurementError(f'cannot open bag {path}: {err}') from err


def _read_rosbags(path: Path, requests: list[_Request]) -> None:
    """Fill ``requests`` from a non-MCAP bag through rosbags (one message at a time)."""
    from hydrobench.io.bag import read_bag

    by_topic: dict[str, list[tuple[_Request, Callable[[Any], float | None]]]] = {}
    for req in requests:
        assert req.spec is not None
        by_topic.setdefault(req.topic, []).append((req, req.spec.getter()))
    buf: dict[str, tuple[list[int], list[float]]] = {r.key: ([], []) for r in requests}
    try:
        for topic, _, t_ns, msg in read_bag(path, list(by_topic)):
            for req, get in by_topic[topic]:
                try:
                    value = get(msg)
                except (AttributeError, TypeError, IndexError) as err:
                    raise MeasurementError(f'{path}: {topic} has no field '
                                           f'{req.spec.text() if req.spec else ""} ({err})'
                                           ) from err
                if value is not None:
                    buf[req.key][0].append(t_ns)
                    buf[req.key][1].append(value)
    except HydrobenchError as err:
        raise MeasurementError(str(err)) from err
    for req in requests:
        t, v = buf[req.key]
        req.times.append(np.asarray(t, dtype=np.int64))
        req.values.append(np.asarray(v, dtype=np.float64))


# ---- MCAP scanning ----------------------------------------------------------------------

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_MESSAGE_INDEX = 7
_OP_DATA_END = 15
_HEAD = struct.Struct('<BQ')
_HEAD_CID = struct.Struct('<BQH')
_FLOAT32 = 'std_msgs/msg/Float32'


class _TruncatedError(Exception):
    """A record runs past the end of its buffer."""


def _str_at(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    if pos + 4 > len(buf):
        raise _TruncatedError
    (n,) = struct.unpack_from('<I', buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise _TruncatedError
    return bytes(buf[pos + 4:end]).decode('utf-8', errors='replace'), end


def _gather(buf: np.ndarray, pos: np.ndarray, dtype: str) -> np.ndarray:
    """Values of ``dtype`` at byte positions ``pos`` of ``buf`` (unaligned reads)."""
    size = np.dtype(dtype).itemsize
    return buf[pos[:, None] + np.arange(size)].view(dtype).ravel()


def _decompress(compression: str, data: bytes, usize: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        import sys

        if sys.version_info >= (3, 14):
            from compression import zstd
        else:
            from backports import zstd
        return zstd.decompress(data)
    if compression == 'lz4':
        from lz4.frame import decompress

        return decompress(data)
    raise MeasurementError(f'unsupported MCAP chunk compression {compression!r}')


class _Channel:
    """A channel of the MCAP file and how to read the requested values of it."""

    def __init__(self, cid: int, topic: str, encoding: str, msgtype: str, schema: tuple[str, str]
                 ) -> None:
        self.cid = cid
        self.topic = topic
        self.encoding = encoding
        self.msgtype = msgtype
        self.schema = schema
        self.requests: list[_Request] = []
        self._store: Any = None

    def deserialize(self, data: bytes) -> Any:
        """A rosbags message object built from the schema stored in the file."""
        if self._store is None:
            from rosbags.typesys import (
                Stores,
                get_types_from_idl,
                get_types_from_msg,
                get_typestore,
            )

            store = get_typestore(Stores.EMPTY)
            encoding, text = self.schema
            if encoding == 'ros2msg':
                store.register(get_types_from_msg(text, self.msgtype))
            elif encoding == 'ros2idl':
                sep = '=' * 80 + '\n'
                parts = text.split(sep)[1:] if text.startswith(sep) else [f'IDL: x\n{text}']
                for part in parts:
                    store.register(get_types_from_idl(part.split('\n', 1)[1]))
            else:
                raise MeasurementError(f'schema encoding {encoding!r} of {self.topic}')
            self._store = store
        return self._store.deserialize_cdr(data, self.msgtype)


class _McapScan:
    """One pass over an MCAP file: topics, and the values of ``requests``."""

    def __init__(self, path: Path, requests: list[_Request]) -> None:
        self.path = path
        self.requests = requests
        self.schemas: dict[int, tuple[str, str, str]] = {}
        self.channels: dict[int, _Channel] = {}
        self.messages = 0
        self.last_ns: int | None = None
        self.truncated = False
        self.intact = 0
        self.size = 0
        self.counts: dict[int, int] = {}
        self.first_ns: dict[int, int] = {}
        self.last_by_cid: dict[int, int] = {}

    def _open(self) -> Any:
        try:
            fobj = self.path.open('rb')
        except OSError as err:
            raise MeasurementError(f'{self.path}: cannot open ({err.strerror or err})') from err
        self.size = os.fstat(fobj.fileno()).st_size
        magic = fobj.read(8)
        if self.size == 0:
            fobj.close()
            raise MeasurementError(f'{self.path}: the file is empty')
        if magic != _MCAP_MAGIC:
            fobj.close()
            raise MeasurementError(f'{self.path}: not an MCAP file (bad magic bytes)')
        return fobj

    def topics(self) -> dict[str, str]:
        """Topic -> message type, from the summary or the first chunks holding channels."""
        with self._open() as fobj:
            summary = self._summary_channels(fobj)
            if summary is not None:
                return summary
        self.run(topics_only=True)
        return {c.topic: c.msgtype for c in self.channels.values()}

    def _summary_channels(self, fobj: Any) -> dict[str, str] | None:
        """Channels from the summary section, or None when there is none (or it is bad)."""
        try:
            from mcap.reader import make_reader

            fobj.seek(0)
            summary = make_reader(fobj).get_summary()
        except Exception:  # noqa: BLE001 - any failure means: scan instead
            return None
        if summary is None:
            return None
        self._check_profile(fobj)
        return {ch.topic: summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas
                else '' for ch in summary.channels.values()}

    def _check_profile(self, fobj: Any) -> None:
        fobj.seek(8)
        head = fobj.read(9)
        if len(head) < 9:
            return
        op, length = _HEAD.unpack(head)
        if op != _OP_HEADER:
            return
        body = fobj.read(min(length, 4096))
        try:
            profile, _ = _str_at(body, 0)
        except _TruncatedError:
            return
        if profile not in ('ros2', ''):
            raise MeasurementError(
                f'{self.path}: an MCAP file of profile {profile!r}; hydrobench reads ROS 2 '
                "recordings (profile 'ros2', CDR messages)")

    def run(self, topics_only: bool = False, count: bool = False,
            max_chunks: int | None = None) -> None:
        """Read the file to its data end (or its last intact record, or ``max_chunks``).

        A chunk is handled once the message index records that follow it are in: with
        them its messages are located without looking at each record.
        """
        chunks = 0
        with self._open() as fobj:
            self._check_profile(fobj)
            fobj.seek(8)
            pos = 8
            pending: tuple[bytes, int] | None = None
            indexes: dict[int, np.ndarray] = {}
            try:
                while True:
                    head = fobj.read(9)
                    if len(head) < 9:
                        self.truncated = True
                        break
                    op, length = _HEAD.unpack(head)
                    if length > self.size - pos - 9:
                        self.truncated = True
                        break
                    if op == _OP_MESSAGE_INDEX and pending is not None:
                        body = fobj.read(length)
                        if len(body) >= 6:
                            (cid, size) = struct.unpack_from('<HI', body, 0)
                            entries = np.frombuffer(body, dtype='<u8', count=min(
                                size, len(body) - 6) // 8, offset=6).reshape(-1, 2)
                            indexes[cid] = entries[:, 1].astype(np.int64)
                        pos += 9 + length
                        continue
                    if pending is not None:
                        self._chunk_messages(pending[0], indexes, topics_only, count,
                                             pending[1])
                        pending, indexes = None, {}
                        self.intact = pos
                        chunks += 1
                    if op in (_OP_DATA_END, _OP_FOOTER) or (
                            max_chunks is not None and chunks >= max_chunks):
                        break
                    if op not in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK):
                        fobj.seek(length, os.SEEK_CUR)
                        pos += 9 + length
                        self.intact = pos
                        continue
                    body = fobj.read(length)
                    if op == _OP_CHUNK:
                        pending = (self._chunk(body), pos)
                    else:
                        self._records(head + body + b'\0\0', topics_only, count)
                    pos += 9 + length
                    if pending is None:
                        self.intact = pos
                if pending is not None:
                    self._chunk_messages(pending[0], indexes, topics_only, count, pending[1])
                    self.intact = pos
            except _TruncatedError:
                self.truncated = True

    def _chunk_messages(self, records: bytes, indexes: dict[int, np.ndarray],
                        topics_only: bool, count: bool, where: int) -> None:
        """Handle one chunk's records: by its message indexes when they cover it all."""
        self.intact = where
        n = len(records) - 2
        arr = np.frombuffer(records, dtype=np.uint8)
        if indexes and all(cid in self.channels for cid in indexes):
            offs = np.sort(np.concatenate(list(indexes.values())))
            if len(offs) and offs[0] >= 0 and offs[-1] + 31 <= n:
                lengths = _gather(arr, offs + 1, '<u8').astype(np.int64)
                cids = _gather(arr, offs + 9, '<u2')
                tiles = int((9 + lengths).sum()) == n and int(offs[-1] + 9 + lengths[-1]) == n
                if tiles and (arr[offs] == _OP_MESSAGE).all() and (
                        offs[1:] >= offs[:-1] + 9 + lengths[:-1]).all():
                    self.messages += len(offs)
                    if topics_only:
                        return
                    for cid, ch in self.channels.items():
                        if ch.requests or count:
                            mine = offs[cids == cid]
                            if len(mine):
                                self._extract(ch, arr, mine, count)
                    return
        self._records(records, topics_only, count)

    def _chunk(self, body: bytes) -> bytes:
        if len(body) < 32:
            raise _TruncatedError
        _, _, usize, crc = struct.unpack_from('<QQQI', body, 0)
        compression, pos = _str_at(body, 28)
        if pos + 8 > len(body):
            raise _TruncatedError
        (csize,) = struct.unpack_from('<Q', body, pos)
        data = body[pos + 8:pos + 8 + csize]
        if len(data) != csize:
            raise _TruncatedError
        try:
            records = _decompress(compression, data, usize)
        except MeasurementError as err:
            raise MeasurementError(f'{self.path}: {err}') from err
        except Exception as err:  # noqa: BLE001 - corrupt compressed data: stop here
            raise _TruncatedError from err
        if len(records) != usize or (crc and zlib.crc32(records) != crc):
            raise _TruncatedError
        return records + b'\0\0'

    def _records(self, buf: bytes, topics_only: bool, count: bool) -> None:
        """Handle the records of ``buf`` (a chunk's content, padded by two bytes)."""
        n = len(buf) - 2
        pos = 0
        unpack = _HEAD_CID.unpack_from
        offsets: dict[int, list[int]] = {cid: [] for cid, ch in self.channels.items()
                                         if ch.requests or count}
        while pos + 9 <= n:
            op, length, cid = unpack(buf, pos)
            if pos + 9 + length > n:
                raise _TruncatedError
            if op == _OP_MESSAGE:
                lst = offsets.get(cid)
                if lst is not None:
                    lst.append(pos)
                elif cid not in self.channels:
                    raise MeasurementError(f'{self.path}: message on channel {cid} before its '
                                           'channel record (corrupt file)')
                self.messages += 1
            elif op == _OP_SCHEMA:
                self._schema(buf[pos + 9:pos + 9 + length])
            elif op == _OP_CHANNEL:
                ch = self._channel(buf[pos + 9:pos + 9 + length])
                if ch.requests or count:
                    offsets[ch.cid] = []
            pos += 9 + length
        if pos != n:
            raise _TruncatedError
        if topics_only:
            return
        arr = np.frombuffer(buf, dtype=np.uint8)
        for cid, offs in offsets.items():
            if offs:
                self._extract(self.channels[cid], arr, np.asarray(offs, dtype=np.int64), count)

    def _schema(self, body: bytes) -> None:
        (sid,) = struct.unpack_from('<H', body, 0)
        name, pos = _str_at(body, 2)
        encoding, pos = _str_at(body, pos)
        text, _ = _str_at(body, pos)
        self.schemas[sid] = (name, encoding, text)

    def _channel(self, body: bytes) -> _Channel:
        cid, sid = struct.unpack_from('<HH', body, 0)
        topic, pos = _str_at(body, 4)
        encoding, _ = _str_at(body, pos)
        name, sencoding, text = self.schemas.get(sid, ('', '', ''))
        ch = _Channel(cid, topic, encoding, name, (sencoding, text))
        self.channels[cid] = ch
        ch.requests = [r for r in self.requests if r.topic == topic]
        if ch.requests and encoding != 'cdr':
            raise MeasurementError(
                f'{self.path}: topic {topic} is encoded {encoding!r}; hydrobench reads ROS 2 '
                'recordings (CDR messages)')
        return ch

    def _extract(self, ch: _Channel, buf: np.ndarray, offs: np.ndarray, count: bool) -> None:
        """Append the times and requested values of the messages at ``offs``."""
        t_ns = _gather(buf, offs + 15, '<u8').astype(np.int64)
        self.last_ns = int(t_ns.max()) if self.last_ns is None else max(self.last_ns,
                                                                        int(t_ns.max()))
        if count:
            self.counts[ch.cid] = self.counts.get(ch.cid, 0) + len(offs)
            lo, hi = int(t_ns.min()), int(t_ns.max())
            self.first_ns[ch.cid] = min(self.first_ns.get(ch.cid, lo), lo)
            self.last_by_cid[ch.cid] = max(self.last_by_cid.get(ch.cid, hi), hi)
        if not ch.requests:
            return
        start = offs + 31
        plen = _gather(buf, offs + 1, '<u8').astype(np.int64) - 22
        little = buf[start + 1] == 1
        for req in ch.requests:
            assert req.spec is not None
            decided, present, values = _fast_values(ch.msgtype, req.spec, buf, start, plen,
                                                    little)
            slow = np.flatnonzero(~decided)
            if len(slow):
                get = req.spec.getter()
                for i in slow:
                    p, n = int(start[i]), int(plen[i])
                    try:
                        value = get(ch.deserialize(buf[p:p + n].tobytes()))
                    except HydrobenchError:
                        raise
                    except AttributeError as err:
                        raise MeasurementError(
                            f'{self.path}: {ch.topic} ({ch.msgtype}) has no field '
                            f'{req.spec.text()!r}') from err
                    except Exception as err:  # noqa: BLE001 - rosbags' many failure types
                        raise MeasurementError(
                            f'{self.path}: cannot decode a {ch.msgtype} message of '
                            f'{ch.topic}: {err}') from err
                    if value is not None:
                        present[i] = True
                        values[i] = value
            req.times.append(t_ns[present])
            req.values.append(values[present])

    def loss_report(self, meta: dict[str, Any] | None, read: int) -> str:
        """What a truncated file lost, in bytes and (with metadata) messages."""
        lost = self.size - self.intact
        if lost == 0:
            text = (f'{self.path} ends after its last complete record, without a summary (its '
                    f'writer did not finish): read {read} messages')
            if self.last_ns is not None:
                text += f' up to t = {self.last_ns / NS:.9f} s'
            total = meta.get('message_count') if isinstance(meta, dict) else None
            if isinstance(total, int) and total > read:
                text += f', {total - read} of {total} messages lost'
            return text
        text = (f'{self.path} is truncated or damaged: read {read} messages'
                + (f' up to t = {self.last_ns / NS:.9f} s' if self.last_ns is not None else '')
                + f'; the last {lost} of {self.size} bytes ({100 * lost / max(self.size, 1):.1f}'
                ' %) could not be read')
        total = meta.get('message_count') if isinstance(meta, dict) else None
        if isinstance(total, int) and total >= read:
            text += f', {total - read} of {total} messages lost'
        return text


def _fast_values(msgtype: str, spec: _FieldSpec, buf: np.ndarray, start: np.ndarray,
                 plen: np.ndarray, little: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(decided, present, values) of a field for the messages at ``start``.

    ``decided`` marks the messages read here (the rest go the slow way), ``present`` those
    that hold the field (a JointState may lack a joint or leave an array empty).
    """
    n = len(start)
    values = np.full(n, np.nan)
    decided = np.zeros(n, dtype=bool)
    plain = spec.index is None and spec.joint is None
    if msgtype in (T.FLOAT64, _FLOAT32) and spec.attrs == ('data',) and plain:
        size = 8 if msgtype == T.FLOAT64 else 4
        decided = little & (plen == 4 + size)
        values[decided] = _gather(buf, start[decided] + 4, '<f8' if size == 8 else '<f4')
        return decided, decided.copy(), values
    if msgtype == T.FLUID_PRESSURE and spec.attrs in (('fluid_pressure',), ('variance',)) \
            and plain:
        flen = np.zeros(n, dtype=np.int64)
        decided = little & (plen >= 16)
        flen[decided] = _gather(buf, start[decided] + 12, '<u4')
        off = 4 + (12 + flen + 7) // 8 * 8 + (8 if spec.attrs[0] == 'variance' else 0)
        decided &= off + 8 <= plen
        values[decided] = _gather(buf, start[decided] + off[decided], '<f8')
        return decided, decided.copy(), values
    if msgtype == T.JOINT_STATE and len(spec.attrs) == 1 and spec.attrs[0] in _JOINT_ARRAYS \
            and (spec.index is None or spec.index >= 0):
        return _joint_values(spec, buf, start, plen, little, values)
    return decided, decided.copy(), values


_JOINT_ARRAYS = ('position', 'velocity', 'effort')


def _joint_layout(raw: bytes) -> tuple[list[str], int, dict[str, tuple[int, int, int]]] | None:
    """Names, end of the names, and per array (count position, data offset, count) of a
    little-endian CDR JointState (``raw`` includes the 4-byte encapsulation header)."""
    try:
        pos = 12
        (flen,) = struct.unpack_from('<I', raw, pos)
        pos += 4 + flen
        pos += -(pos - 4) % 4
        (count,) = struct.unpack_from('<I', raw, pos)
        pos += 4
        names = []
        for _ in range(count):
            pos += -(pos - 4) % 4
            (slen,) = struct.unpack_from('<I', raw, pos)
            names.append(raw[pos + 4:pos + 3 + slen].decode('utf-8', errors='replace'))
            pos += 4 + slen
        names_end = pos
        arrays = {}
        for name in _JOINT_ARRAYS:
            pos += -(pos - 4) % 4
            count_pos = pos
            (k,) = struct.unpack_from('<I', raw, pos)
            pos += 4
            if k:
                pos += -(pos - 4) % 8
            arrays[name] = (count_pos, pos, k)
            pos += 8 * k
    except struct.error:
        return None
    if pos > len(raw):
        return None
    return names, names_end, arrays


def _joint_values(spec: _FieldSpec, buf: np.ndarray, start: np.ndarray, plen: np.ndarray,
                  little: np.ndarray, values: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """JointState values: the layout of the first message, checked on all with numpy.

    A message whose length, frame id, joint names or array sizes differ from the first
    one's is left to the slow path.
    """
    decided = np.zeros(len(start), dtype=bool)
    present = np.zeros(len(start), dtype=bool)
    if not little.any():
        return decided, present, values
    first = int(np.argmax(little))
    p0, n0 = int(start[first]), int(plen[first])
    layout = _joint_layout(buf[p0:p0 + n0].tobytes())
    if layout is None:
        return decided, present, values
    names, names_end, arrays = layout
    rows = np.flatnonzero(little & (plen == n0))
    ref = buf[p0 + 12:p0 + names_end]
    if len(ref):
        same = (buf[start[rows][:, None] + 12 + np.arange(len(ref))] == ref).all(axis=1)
        rows = rows[same]
    for count_pos, _, k in arrays.values():
        rows = rows[_gather(buf, start[rows] + count_pos, '<u4') == k]
    decided[rows] = True
    _, offset, count = arrays[spec.attrs[0]]
    if spec.joint is not None:
        if spec.joint not in names:
            return decided, present, values
        index = names.index(spec.joint)
    else:
        index = spec.index or 0
    if index < count:
        present[rows] = True
        values[rows] = _gather(buf, start[rows] + offset + 8 * index, '<f8')
    return decided, present, values


# ---- inspection and templates -----------------------------------------------------------

def inspect(path: str | os.PathLike[str], fmt: str = 'auto', mapping: Mapping | None = None
            ) -> dict[str, Any]:
    """What a file holds, for templates and listings: format, columns, time, dialect."""
    p = Path(path)
    fmt = detect_format(p, fmt)
    if fmt == 'bag':
        files, _, storage = _bag_files(p)
        topics = _bag_topics(files, storage, p)
        columns = []
        for topic, msgtype in sorted(topics.items()):
            if msgtype in (T.FLOAT64, _FLOAT32):
                columns.append(ColumnInfo(topic, topic=topic, field='data', msgtype=msgtype))
            elif msgtype == T.FLUID_PRESSURE:
                columns.append(ColumnInfo(topic, topic=topic, msgtype=msgtype))
            elif msgtype == T.JOINT_STATE:
                for f in _joint_arrays_present(files, storage, topic):
                    columns.append(ColumnInfo(f, topic=topic, field=f, msgtype=msgtype))
            elif topic not in (T.CLOCK_TOPIC.name, T.DIAGNOSTICS.name, '/rosout',
                               '/parameter_events'):
                columns.append(ColumnInfo(topic, topic=topic, msgtype=msgtype))
        act = 'motor' if T.MOTOR_JOINT_STATE.name in topics and \
            T.CYLINDER_JOINT_STATE.name not in topics else 'cylinder'
        return {'format': 'bag', 'columns': columns, 'time': None, 'layout': 'shared',
                'dialect': None, 'actuator': act, 'notes': []}
    table = _read_csv(p, mapping) if fmt == 'csv' else _read_mat(p)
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


def _joint_arrays_present(files: list[Path], storage: str, topic: str) -> list[str]:
    """The JointState arrays that the first messages of ``topic`` fill (MCAP; else all)."""
    if storage != 'mcap':
        return list(_JOINT_ARRAYS)
    requests = [_Request(f, topic, f, _FieldSpec((f,), index=0)) for f in _JOINT_ARRAYS]
    _McapScan(files[0], requests).run(max_chunks=4)
    if not any(r.times for r in requests):
        return list(_JOINT_ARRAYS)
    return [r.key for r in requests if any(len(a) for a in r.times)]


def _increasing(col: np.ndarray) -> bool:
    finite = col[np.isfinite(col)]
    return len(finite) > 2 and bool((np.diff(finite) > 0).all())


def mapping_template(path: str | os.PathLike[str], fmt: str = 'auto') -> str:
    """A starting mapping (YAML text) for the file at ``path``."""
    info = inspect(path, fmt)
    return template(os.fspath(path), info['format'], info['columns'], time=info['time'],
                    layout=info['layout'], dialect=info['dialect'], actuator=info['actuator'],
                    notes=info['notes'])


# ---- writing a bag ------------------------------------------------------------------------

def write_bag(run: MeasuredRun, out: str | os.PathLike[str], *,
              custom_data: dict[str, str] | None = None, window: float = 1.0) -> int:
    """Write ``run`` as a bench bag (messages in time order); return the message count.

    Pressures go to FluidPressure (absolute Pa), joint quantities to one JointState per
    instant when they share their times, everything else to Float64.
    """
    from hydrobench.io.bag import BagWriter
    from hydrobench.io.samples import JOINT_NAMES

    streams: list[tuple[np.ndarray, Callable[[Any], Callable[[int, int], None]], Any]] = []
    for name, s in run.signals.items():
        if len(s) and s.times[0] + run.origin_ns / NS < 0:
            raise MeasurementError(
                f'{run.path}: {name} starts at {s.times[0]:g} s; a bag cannot hold negative '
                'times: set time.offset (or time.start_at_zero: true) in the mapping')
        if not np.isfinite(s.values).all():
            bad = int(np.flatnonzero(~np.isfinite(s.values))[0])
            raise MeasurementError(f'{run.path}: {name} is not finite at t = {s.times[bad]:g} s')
    joint_topic = T.JOINT_STATE_TOPICS[run.actuator].name
    joint_name = JOINT_NAMES[run.actuator]
    joints = [n for n in _JOINT_ARRAYS if n in run.signals]
    groups: list[list[str]] = []
    for n in joints:
        for g in groups:
            if np.array_equal(run.signals[g[0]].times, run.signals[n].times):
                g.append(n)
                break
        else:
            groups.append([n])
    t_ns_of: dict[str, np.ndarray] = {}
    by_id: dict[int, np.ndarray] = {}
    for name, s in run.signals.items():
        if id(s.times) not in by_id:
            by_id[id(s.times)] = run.origin_ns + np.round(s.times * NS).astype(np.int64)
        t_ns_of[name] = by_id[id(s.times)]
    count = 0
    empty = np.empty(0)

    def scalar(topic: str, writer: Callable[[str, int, float], None]) -> Callable[..., Any]:
        def bind(vals: list[float]) -> Callable[[int, int], None]:
            return lambda t, i: writer(topic, t, vals[i])
        return bind

    try:
        bag = BagWriter(out, custom_data=custom_data)
    except HydrobenchError as err:
        raise MeasurementError(str(err)) from err
    with bag:
        for name, s in run.signals.items():
            if name in joints:
                continue
            sig = SIGNALS[name]
            topic = sig.topic_for(run.actuator)
            writer = bag.write_fluid_pressure if sig.is_pressure else bag.write_float64
            streams.append((t_ns_of[name], scalar(topic, writer), s.values))
        for g in groups:
            arrays = [run.signals[n].values if n in g else None for n in _JOINT_ARRAYS]

            def joint_bind(vals: list[list[float] | None], w: Any = bag.write_joint_state
                           ) -> Callable[[int, int], None]:
                pv, vv, ev = vals

                def write(t: int, i: int) -> None:
                    w(joint_topic, t, joint_name,
                      pv[i] if pv is not None else empty,
                      vv[i] if vv is not None else empty,
                      ev[i] if ev is not None else empty)
                return write

            streams.append((t_ns_of[g[0]], joint_bind, arrays))
        if not streams:
            raise MeasurementError(f'{run.path}: no signals to write')
        start = min(int(t[0]) for t, _, _ in streams if len(t))
        end = max(int(t[-1]) for t, _, _ in streams if len(t))
        step = max(1, int(window * NS))
        cursors = [0] * len(streams)
        edge = start
        while edge <= end:
            edge += step
            parts_t, parts_s, parts_i, bound = [], [], [], []
            for k, (t, bind, vals) in enumerate(streams):
                i0 = cursors[k]
                i1 = int(np.searchsorted(t, edge, side='left')) if edge <= end else len(t)
                cursors[k] = i1
                if i1 <= i0:
                    bound.append(None)
                    continue
                parts_t.append(t[i0:i1])
                parts_s.append(np.full(i1 - i0, k, dtype=np.int64))
                parts_i.append(np.arange(i1 - i0, dtype=np.int64))
                if isinstance(vals, list):
                    bound.append(bind([None if v is None else v[i0:i1].tolist() for v in vals]))
                else:
                    bound.append(bind(vals[i0:i1].tolist()))
            if not parts_t:
                continue
            tt = np.concatenate(parts_t)
            ss = np.concatenate(parts_s)
            ii = np.concatenate(parts_i)
            order = np.lexsort((ss, tt))
            for t, s, i in zip(tt[order].tolist(), ss[order].tolist(), ii[order].tolist(),
                               strict=True):
                bound[s](t, i)
            count += len(order)
    return count


# ---- bag info -----------------------------------------------------------------------------

@dataclass
class BagInfo:
    """What ``ros2 bag info`` shows: files, size, storage, time range, topics and counts."""

    path: str
    files: list[str]
    size: int
    storage: str
    start_ns: int | None
    end_ns: int | None
    messages: int
    topics: list[tuple[str, str, int, str]]
    notes: list[str] = field(default_factory=list)

    @property
    def duration_ns(self) -> int:
        """End minus start, ns (0 for an empty bag)."""
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        return {
            'path': self.path, 'files': self.files, 'size_bytes': self.size,
            'storage': self.storage, 'start_ns': self.start_ns, 'end_ns': self.end_ns,
            'duration_s': self.duration_ns / NS, 'messages': self.messages,
            'topics': [{'name': n, 'type': t, 'count': c, 'serialization_format': f}
                       for n, t, c, f in self.topics],
            'notes': self.notes,
        }

    def text(self) -> str:
        """The ``ros2 bag info`` style listing (times in UTC)."""
        def stamp(ns: int | None) -> str:
            if ns is None:
                return '-'
            sec, nsec = divmod(ns, NS)
            when = datetime.fromtimestamp(sec, tz=UTC).strftime('%b %d %Y %H:%M:%S')
            return f'{when}.{nsec:09d} UTC ({sec}.{nsec:09d})'

        size = float(self.size)
        unit = 'B'
        for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB'):
            if size < 1024 or unit == 'TiB':
                break
            size /= 1024
        width = max((len(n) for n, _, _, _ in self.topics), default=0)
        twidth = max((len(t) for _, t, _, _ in self.topics), default=0)
        lines = [
            f'Files:             {", ".join(self.files)}',
            f'Bag size:          {size:.1f} {unit}',
            f'Storage id:        {self.storage}',
            f'Duration:          {self.duration_ns / NS:.9f}s',
            f'Start:             {stamp(self.start_ns)}',
            f'End:               {stamp(self.end_ns)}',
            f'Messages:          {self.messages}',
        ]
        label = 'Topic information: '
        for k, (name, msgtype, cnt, fmt) in enumerate(self.topics):
            lines.append(f'{label if k == 0 else " " * len(label)}Topic: {name:<{width}} | '
                         f'Type: {msgtype:<{twidth}} | Count: {cnt} | '
                         f'Serialization Format: {fmt}')
        if not self.topics:
            lines.append(f'{label}none')
        lines += [f'Note:              {n}' for n in self.notes]
        return '\n'.join(lines)


def _has_footer(path: Path) -> bool:
    with path.open('rb') as fobj:
        size = fobj.seek(0, os.SEEK_END)
        if size < 8 + 37:
            return False
        fobj.seek(size - 37)
        tail = fobj.read(37)
    return tail[:1] == bytes([_OP_FOOTER]) and tail[-8:] == _MCAP_MAGIC


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Topics, types, counts and time range of a bag (directory, .mcap or .db3)."""
    p = Path(path)
    if not p.exists():
        raise MeasurementError(f'{p}: no such bag')
    if p.is_file() and p.suffix not in ('.mcap', '.db3'):
        with p.open('rb') as fobj:
            if fobj.read(8) != _MCAP_MAGIC:
                raise MeasurementError(f'{p}: not a bag (neither a rosbag2 directory nor an '
                                       'MCAP file)')
    if p.is_dir() and not _is_bag_dir(p):
        raise MeasurementError(f'{p}: not a bag (no metadata.yaml, .mcap or .db3)')
    files, meta, storage = _bag_files(p)
    size = sum(f.stat().st_size for f in files)
    intact = storage != 'mcap' or all(_has_footer(f) for f in files)
    notes: list[str] = []
    if meta is not None and intact:
        try:
            return _info_from_metadata(p, files, meta, size, storage)
        except (KeyError, TypeError, ValueError) as err:
            notes.append(f'metadata.yaml unreadable ({err}); counted from the data')
    if storage != 'mcap':
        raise MeasurementError(f'{p}: {storage} bag without readable metadata.yaml')
    if intact:
        summary = _info_from_summary(p, files, size)
        if summary is not None:
            if meta is None and p.is_dir():
                summary.notes.append('no metadata.yaml: taken from the MCAP summary')
            return summary
    if meta is None and p.is_dir():
        notes.append('no metadata.yaml (the writer did not finish?): counted from the intact '
                     'chunks; hydrobench.io.recover_bag rebuilds the bag')
    counts: dict[tuple[str, str, str], int] = {}
    first: int | None = None
    last: int | None = None
    total = 0
    for f in files:
        scan = _McapScan(f, [])
        scan.run(count=True)
        for cid, ch in scan.channels.items():
            key = (ch.topic, ch.msgtype, ch.encoding)
            counts[key] = counts.get(key, 0) + scan.counts.get(cid, 0)
            if cid in scan.first_ns:
                first = scan.first_ns[cid] if first is None else min(first, scan.first_ns[cid])
                last = scan.last_by_cid[cid] if last is None else max(
                    last, scan.last_by_cid[cid])
        total += scan.messages
        if scan.truncated:
            notes.append(scan.loss_report(meta, total))
    topics = sorted((k[0], k[1], c, k[2]) for k, c in counts.items())
    return BagInfo(str(p), [f.name for f in files], size, storage, first, last, total, topics,
                   notes)


def _info_from_summary(p: Path, files: list[Path], size: int) -> BagInfo | None:
    """Info from the MCAP summary sections (statistics, channels), or None without one."""
    from mcap.reader import make_reader

    counts: dict[tuple[str, str, str], int] = {}
    first: int | None = None
    last: int | None = None
    total = 0
    for f in files:
        scan = _McapScan(f, [])
        try:
            with f.open('rb') as fobj:
                scan.size = os.fstat(fobj.fileno()).st_size
                scan._check_profile(fobj)
                fobj.seek(0)
                summary = make_reader(fobj).get_summary()
        except MeasurementError:
            raise
        except Exception:  # noqa: BLE001 - a bad summary: count from the data instead
            return None
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            key = (ch.topic, schema.name if schema else '', ch.message_encoding)
            counts[key] = counts.get(key, 0) + stats.channel_message_counts.get(cid, 0)
        if stats.message_count:
            first = stats.message_start_time if first is None else min(
                first, stats.message_start_time)
            last = stats.message_end_time if last is None else max(last, stats.message_end_time)
        total += stats.message_count
    topics = sorted((k[0], k[1], c, k[2]) for k, c in counts.items())
    return BagInfo(str(p), [f.name for f in files], size, 'mcap', first, last, total, topics)


def _info_from_metadata(p: Path, files: list[Path], meta: dict[str, Any], size: int,
                        storage: str) -> BagInfo:
    topics = []
    for entry in meta.get('topics_with_message_count') or []:
        tm = entry['topic_metadata']
        topics.append((tm['name'], tm['type'], int(entry['message_count']),
                       tm.get('serialization_format', 'cdr')))
    topics.sort()
    total = int(meta.get('message_count', sum(t[2] for t in topics)))
    start = int(meta['starting_time']['nanoseconds_since_epoch'])
    duration = int(meta['duration']['nanoseconds'])
    if total == 0:
        return BagInfo(str(p), [f.name for f in files], size, storage, None, None, 0, topics)
    return BagInfo(str(p), [f.name for f in files], size, storage, start, start + duration,
                   total, topics)
