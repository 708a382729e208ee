"""A scope-style CSV (semicolon, decimal comma, multi-line header, one time column per
signal, channels of different lengths) imports with nothing but a mapping."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from hydrobench.io.mapping import load_mapping, parse_mapping
from hydrobench.io.measurements import inspect, mapping_template, read_measurement

REPO = Path(__file__).resolve().parents[1]
SCOPE_MAP = REPO / 'config' / 'mappings' / 'scope_csv.yaml'
P_ATM = 101325.0
N = 400


@pytest.fixture()
def hydrobench(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN201
    """``hydrobench.cli.main.main`` with the data subcommands registered."""
    from hydrobench.cli import main as cli

    return cli.main


def _comma(x: float) -> str:
    return repr(float(x)).replace('.', ',')


def _channels() -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """name -> (times ms, values in the file's unit, unit); the position runs at half rate."""
    t = np.arange(N) * 1.0 - 50.0
    k = np.arange(N)
    return {
        'MAIN.fPressureA': (t, 20.0 + 0.05 * k, 'bar'),
        'MAIN.fPressureB': (t + 0.25, 80.0 - 0.05 * k, 'bar'),
        'MAIN.fPressureP': (t, np.full(N, 100.0), 'bar'),
        'MAIN.fPosition': (t[::2], 150.0 + 0.1 * k[::2], 'mm'),
        'MAIN.fValveCmd': (t, np.where(k >= 100, 0.0, 5.0), 'V'),
        'MAIN.nState': (t, np.full(N, 3.0), ''),
    }


def write_scope_csv(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    """The export: metadata lines, a blank line, names, units, then paired columns."""
    ch = _channels()
    lines = [
        'Scope Project;bench_test.tcscopex',
        'Start;01.05.2024 10:00:00,000',
        'Sample time;1 ms',
        '',
        ';'.join(f'Time;{name}' for name in ch),
        ';'.join(f'ms;{unit}' for _, _, unit in ch.values()),
    ]
    for i in range(N):
        cells = []
        for t, v, _ in ch.values():
            cells += [_comma(t[i]), _comma(v[i])] if i < len(t) else ['', '']
        lines.append(';'.join(cells))
    path.write_text('\r\n'.join(lines) + '\r\n', encoding='cp1252')
    return ch


def test_scope_csv_imports_with_only_a_mapping(tmp_path: Path, hydrobench) -> None:
    csv = tmp_path / 'scope_export.csv'
    ch = write_scope_csv(csv)
    # The shipped mapping has no offset; the export starts 50 ms before the trigger.
    raw = yaml.safe_load(SCOPE_MAP.read_text())
    raw['time']['offset'] = '50 ms'
    mapping = tmp_path / 'scope.yaml'
    mapping.write_text(yaml.safe_dump(raw))
    bag = tmp_path / 'bag'
    assert hydrobench(['import', str(csv), '--map', str(mapping), '-o', str(bag),
                       '--quiet']) == 0
    run = read_measurement(bag)
    assert set(run.signals) == {'p_a', 'p_b', 'p_supply', 'position', 'command'}
    t_a, pa, _ = ch['MAIN.fPressureA']
    np.testing.assert_allclose(run.signals['p_a'].times, (t_a + 50.0) / 1e3, atol=1e-9)
    np.testing.assert_allclose(run.signals['p_a'].values, pa * 1e5 + P_ATM, rtol=1e-15)
    t_b, _, _ = ch['MAIN.fPressureB']
    np.testing.assert_allclose(run.signals['p_b'].times, (t_b + 50.0) / 1e3, atol=1e-9)
    t_x, x, _ = ch['MAIN.fPosition']
    assert len(run.signals['position']) == N // 2
    np.testing.assert_allclose(run.signals['position'].values, x * 1e-3, rtol=1e-15)
    u = ch['MAIN.fValveCmd'][1]
    np.testing.assert_array_equal(run.signals['command'].values, (u - 5.0) * -2.0)
    measured = read_measurement(csv, mapping)
    assert measured.unmapped == []


def test_scope_layout_is_detected(tmp_path: Path) -> None:
    csv = tmp_path / 'scope_export.csv'
    write_scope_csv(csv)
    info = inspect(csv)
    assert info['layout'] == 'pairs'
    assert info['dialect'] == {'delimiter': ';', 'decimal': ',', 'data_row': 7,
                               'header_row': 5, 'units_row': 6}
    values = [c for c in info['columns'] if not c.is_time]
    assert [c.name for c in values][:2] == ['MAIN.fPressureA', 'MAIN.fPressureB']
    assert [c.unit for c in values] == ['bar', 'bar', 'bar', 'mm', 'V', None]


def test_template_of_a_scope_csv_imports(tmp_path: Path, hydrobench,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / 'scope_export.csv'
    write_scope_csv(csv)
    assert hydrobench(['import', str(csv), '--print-map']) == 0
    text = capsys.readouterr().out
    assert text == mapping_template(csv)
    assert 'layout: pairs' in text and 'offset: 0.05 s' in text
    assert '#   - MAIN.nState' in text
    mapping = tmp_path / 'generated.yaml'
    mapping.write_text(text)
    m = load_mapping(mapping)
    # Names like MAIN.fPressureA are not guessed: the template lists them for the user.
    assert m.signals == {}
    edited = yaml.safe_load(text)
    edited['signals'] = {'p_a': {'column': 'MAIN.fPressureA', 'unit': 'bar',
                                 'pressure': 'gauge'}}
    run = read_measurement(csv, parse_mapping(edited, 'edited.yaml'))
    assert run.signals['p_a'].times[0] == 0.0
    assert 'MAIN.nState' in run.unmapped


def test_template_guesses_plain_names(tmp_path: Path) -> None:
    csv = tmp_path / 'plain.csv'
    csv.write_text('Zeit [s]\tp_A [bar]\tpB (bar)\tx [mm]\tU [V]\tT_oil [degC]\n'
                   + ''.join(f'{i * 0.01:.2f}\t{i}\t{2 * i}\t{3 * i}\t0\t40\n'
                             for i in range(20)))
    text = mapping_template(csv)
    m = parse_mapping(yaml.safe_load(text), 'gen.yaml')
    assert {n: (s.column, s.unit, s.gauge) for n, s in m.signals.items()} == {
        'p_a': ('p_A [bar]', 'bar', True), 'p_b': ('pB (bar)', 'bar', True),
        'position': ('x [mm]', 'mm', False), 'command': ('U [V]', 'V', False)}
    assert m.time.column == 'Zeit [s]'
    run = read_measurement(csv, m)
    assert run.unmapped == ['T_oil [degC]']
    np.testing.assert_allclose(run.signals['position'].values, 3e-3 * np.arange(20))
