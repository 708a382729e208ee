"""The CSV reader's bulk path gives exactly what Python's float() makes of each cell, and
leaves files it cannot take as they are to the careful line-by-line path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydrobench.io.mapping import parse_mapping
from hydrobench.io.measurements import MeasurementError, read_measurement

MAP = {'format': 'csv', 'csv': {'delimiter': ';', 'decimal': ','},
       'time': {'column': 't', 'unit': 's'},
       'signals': {'command': {'column': 'u', 'unit': 'V'}}}


def _write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / 'rec.csv'
    path.write_text('\n'.join(lines) + '\n', encoding='utf-8')
    return path


def test_bulk_path_values_are_exactly_float_of_the_text(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    values = rng.normal(0.0, 1.0, 5000) * 10.0 ** rng.integers(-12, 12, 5000)
    texts = [repr(float(v)) for v in values]
    lines = ['# export', 't;u'] + [f'{k * 1e-3!r};{s}'.replace('.', ',')
                                   for k, s in enumerate(texts)]
    run = read_measurement(_write(tmp_path, lines), parse_mapping(MAP, 'm.yaml'))
    expected = np.array([float(s) for s in texts])
    assert np.array_equal(run.signals['command'].values, expected)
    assert np.array_equal(run.signals['command'].times,
                          np.array([float(repr(k * 1e-3)) for k in range(5000)]))


def test_comment_and_blank_lines_inside_the_data_are_skipped(tmp_path: Path) -> None:
    rows = [f'{k},0;{k + 0.5}'.replace('.', ',') for k in range(10)]
    lines = ['t;u', *rows[:4], '', '# pause', *rows[4:]]
    run = read_measurement(_write(tmp_path, lines), parse_mapping(MAP, 'm.yaml'))
    assert run.signals['command'].values.tolist() == [k + 0.5 for k in range(10)]


def test_error_names_the_line_after_blank_lines(tmp_path: Path) -> None:
    rows = [f'{t};1'.replace('.', ',') for t in (0, 1, 2, 3, 2.5, 4, 5, 6, 7)]
    lines = ['t;u', *rows[:2], '', '', *rows[2:]]
    with pytest.raises(MeasurementError, match='goes backwards at line 8'):
        read_measurement(_write(tmp_path, lines), parse_mapping(MAP, 'm.yaml'))
