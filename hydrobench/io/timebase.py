"""Absolute start times of exports: Windows FILETIME, MATLAB datenum, datetime text.

An export that knows when it was recorded gives the bag that date, so that viewers show
the real time. The sources and their epochs:

- FILETIME (TwinCAT Scope's ``Starttime of export`` line, or its time columns with the
  "Full Timestamp" option): integer ticks of 100 ns since 1601-01-01 00:00 UTC;
  ``ns_since_1970 = (ticks - 116 444 736 000 000 000) * 100``.
- MATLAB datenum: days since year 0 (proleptic Gregorian, day 1 = 0000-01-01), so that
  datenum 719 529 is 1970-01-01 00:00; ``s_since_1970 = (datenum - 719 529) * 86 400``.
  A double near 7.4e5 resolves about 10 us.
- datetime text ('2024-05-01 10:00:00.125', ISO 8601 with or without an offset, or
  '01.05.2024 10:00:00,125'): read with pandas; without an offset it is taken as UTC
  unless the mapping gives ``time.timezone``.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = [
    'DateTextError',
    'FILETIME_1970',
    'DATENUM_1970',
    'datenum_ns',
    'filetime_ns',
    'is_datetime_text',
    'parse_datetimes',
    'time_kind',
]

FILETIME_1970 = 116_444_736_000_000_000
"""FILETIME ticks (100 ns since 1601-01-01 UTC) at 1970-01-01 00:00 UTC."""
DATENUM_1970 = 719_529.0
"""MATLAB datenum (days since year 0) of 1970-01-01 00:00."""
NS = 1_000_000_000
_DAY_NS = 86_400 * NS

# Plausible recording dates, 1990 .. 2100, in each representation.
_DATENUM_RANGE = (726_834.0, 767_011.0)
_FILETIME_RANGE = (1.0e17 * 1.26, 1.0e17 * 1.6)


def filetime_ns(ticks: int | np.ndarray) -> int | np.ndarray:
    """Nanoseconds since 1970-01-01 UTC of FILETIME ticks (exact for integers)."""
    if isinstance(ticks, np.ndarray):
        if ticks.dtype.kind == 'f':
            return np.round((ticks - FILETIME_1970) * 100.0).astype(np.int64)
        return (ticks.astype(np.int64) - FILETIME_1970) * 100
    return (int(ticks) - FILETIME_1970) * 100


def datenum_ns(days: float | np.ndarray) -> int | np.ndarray:
    """Nanoseconds since 1970-01-01 UTC of MATLAB datenums (to the double's resolution)."""
    if isinstance(days, np.ndarray):
        return np.round((days - DATENUM_1970) * _DAY_NS).astype(np.int64)
    return round((float(days) - DATENUM_1970) * _DAY_NS)


def time_kind(values: np.ndarray) -> str | None:
    """'datenum' or 'filetime' when an increasing time column reads as one, else None.

    A datenum lies between the years 1990 and 2100 (726 834 .. 767 011) and steps by less
    than 1e-4 days (8.6 s); a time in seconds of that size and step would be a 10 kHz
    clock eight days after its start. FILETIME ticks of those years are 1.26e17 .. 1.6e17.
    """
    finite = values[np.isfinite(values)]
    if len(finite) < 2:
        return None
    lo, hi = float(finite[0]), float(finite[-1])
    if _FILETIME_RANGE[0] <= lo <= hi <= _FILETIME_RANGE[1]:
        return 'filetime'
    if _DATENUM_RANGE[0] <= lo <= hi <= _DATENUM_RANGE[1]:
        step = float(np.median(np.diff(finite[:1000])))
        if 0 < step < 1e-4:
            return 'datenum'
    return None


_ISO = re.compile(r'\d{4}-\d\d-\d\d[T ]\d\d:\d\d(:\d\d([.,]\d+)?)?(Z|[+-]\d\d:?\d\d)?')
_DOTTED = re.compile(r'\d\d?\.\d\d?\.\d{4} \d\d?:\d\d(:\d\d([.,]\d+)?)?')


def is_datetime_text(cell: str) -> bool:
    """Whether a cell is a date and time ('2024-05-01T10:00:00.5Z', '01.05.2024 10:00:00,5')."""
    cell = cell.strip().strip('"')
    return bool(_ISO.fullmatch(cell) or _DOTTED.fullmatch(cell))


class DateTextError(ValueError):
    """A cell of a datetime column that is not a date and time of the column's form."""

    def __init__(self, row: int, cell: str, example: str) -> None:
        super().__init__(f'{cell!r} is not a date and time like {example!r}')
        self.row = row


def parse_datetimes(cells: list[str] | np.ndarray, timezone: str | None = None
                    ) -> np.ndarray:
    """Nanoseconds since 1970-01-01 UTC of datetime cells (empty cells -> the int64
    minimum, NaT). DateTextError names the first other cell that is not a datetime;
    ValueError an unknown ``timezone``."""
    import pandas as pd

    text = pd.Series(np.asarray(cells, dtype=object)).astype(str).str.strip().str.strip('"')
    first = next((c for c in text if c), '')
    if _DOTTED.fullmatch(first):
        text = text.str.replace(',', '.', regex=False)
        fmt = '%d.%m.%Y %H:%M:%S.%f' if '.' in first.replace(',', '.').split(' ')[1] else (
            '%d.%m.%Y %H:%M:%S' if first.count(':') == 2 else '%d.%m.%Y %H:%M')
    else:
        text = text.str.replace(',', '.', regex=False)
        fmt = 'ISO8601'
    blank = (text == '').to_numpy()
    try:
        stamps = pd.to_datetime(text.where(~blank, None), format=fmt, errors='coerce')
    except (ValueError, TypeError):
        stamps = pd.to_datetime(text.where(~blank, None), format=fmt, errors='coerce',
                                utc=True)
    bad = np.flatnonzero(stamps.isna().to_numpy() & ~blank)
    if len(bad):
        raise DateTextError(int(bad[0]), str(text.iloc[int(bad[0])]), first)
    if stamps.dt.tz is None:
        try:
            stamps = stamps.dt.tz_localize(timezone or 'UTC')
        except Exception as err:  # noqa: BLE001 - pandas' many zone errors
            raise ValueError(f'unknown time zone {timezone!r} ({err})') from None
    return stamps.dt.tz_convert('UTC').dt.as_unit('ns').astype('int64').to_numpy()
