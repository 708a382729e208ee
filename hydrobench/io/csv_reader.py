"""CSV and text exports: dialect (delimiter, decimal mark, comments, header rows) and columns."""

from __future__ import annotations

import codecs
import math
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from hydrobench.config.units import UnitError, kind_of
from hydrobench.io.mapping import Mapping
from hydrobench.io.mcap_records import MCAP_MAGIC
from hydrobench.io.measurement import MeasurementError
from hydrobench.io.table import Table, unit_hint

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
    if raw.startswith(MCAP_MAGIC):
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
    units = [u or unit_hint(n) for u, n in zip(units, names, strict=True)]
    return _TextLayout(encoding, comment, d, names, units, data_line, names_line, units_line)


def _fit(cells: list[str], n: int) -> list[str]:
    return (cells + [''] * n)[:n]


def _show_delim(d: str) -> str:
    return {'\t': 'tab', ' ': 'whitespace'}.get(d, repr(d))


def _clip(text: str, n: int = 60) -> str:
    text = text.strip()
    return repr(text if len(text) <= n else text[:n] + '...')


def read_csv(path: Path, m: Mapping | None) -> Table:
    """All columns of a text export as float arrays (NaN for empty cells)."""
    lay = _text_layout(path, m)
    d = lay.dialect
    data = _read_fast(path, lay)
    if data is not None:
        def where(row: int) -> str:
            return f'line {_line_of(path, lay, row)}'
    else:
        data, lines = _read_careful(path, lay)

        def where(row: int) -> str:
            return f'line {lines[row]}'
    dialect = {'delimiter': {'\t': 'tab', ' ': 'space'}.get(d.delimiter, d.delimiter),
               'decimal': d.decimal, 'data_row': lay.data_line + 1}
    if lay.names_line is not None:
        dialect['header_row'] = lay.names_line + 1
    if lay.units_line is not None:
        dialect['units_row'] = lay.units_line + 1
    return Table(path=path, format='csv', names=lay.names,
                 columns=[np.ascontiguousarray(data[:, j]) for j in range(d.ncols)],
                 units=lay.units, where=where, dialect=dialect)


def _data_lines(fobj: TextIO, lay: _TextLayout) -> Iterator[tuple[int, str]]:
    """(1-based line number, text) of the data lines: after the header, neither blank nor
    a comment."""
    for _ in range(lay.data_line):
        fobj.readline()
    for number, line in enumerate(fobj, start=lay.data_line + 1):
        if line.strip() and not line.lstrip().startswith(lay.comment):
            yield number, line


def _line_of(path: Path, lay: _TextLayout, row: int) -> int:
    """The line number of data row ``row`` (0-based), found by reading the file again."""
    with path.open('r', encoding=lay.encoding, errors='replace', newline=None) as fobj:
        for k, (number, _) in enumerate(_data_lines(fobj, lay)):
            if k == row:
                return number
    raise IndexError(row)


def _read_fast(path: Path, lay: _TextLayout) -> np.ndarray | None:
    """All data rows at once with pandas' C parser, or None when the file needs the
    careful path (any cell that is not a number, a comment or odd line, a short row of
    only empty cells, bare CR line ends): that path then reads it, or says what is wrong.
    """
    import pandas as pd

    d = lay.dialect
    with path.open('rb') as fobj:
        head = fobj.read(1 << 16)
    if head.count(b'\r') != head.count(b'\r\n'):
        return None
    try:
        frame = pd.read_csv(
            path, sep=r'\s+' if d.delimiter == ' ' else d.delimiter, decimal=d.decimal,
            header=None, names=range(d.ncols), skiprows=lay.data_line, dtype=np.float64,
            na_values=[''], keep_default_na=False, encoding=lay.encoding,
            encoding_errors='replace', quotechar='"', skipinitialspace=True, engine='c')
    except (ValueError, TypeError, IndexError, pd.errors.ParserError, OSError):
        return None
    data = frame.to_numpy(dtype=np.float64)
    if data.ndim != 2 or len(data) == 0 or data.shape[1] != d.ncols or \
            np.isnan(data).all(axis=1).any():
        return None
    return data


def _read_careful(path: Path, lay: _TextLayout) -> tuple[np.ndarray, np.ndarray]:
    """Data rows and their line numbers, block by block, naming the first bad cell."""
    d = lay.dialect
    blocks: list[np.ndarray] = []
    line_numbers: list[np.ndarray] = []
    empty = re.compile(f'(?:^|(?<={re.escape(d.delimiter)}))(?={re.escape(d.delimiter)}|$)')
    with path.open('r', encoding=lay.encoding, errors='replace', newline=None) as fobj:
        block: list[str] = []
        numbers: list[int] = []
        for number, line in _data_lines(fobj, lay):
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
    return data, np.concatenate(line_numbers)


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
