"""Generated bad measurement files and mappings: each reads, or fails with one line naming the
file (no traceback, no other exception type, no hang); generated valid files read back.

Bases, mutated by line, cell and byte: a TwinCAT Scope CSV export (the dialect
test/test_import_real.py writes), its mapping from the template, .mat files (v4 and v5 by
scipy.io.savemat, v7.3 by h5py as MATLAB lays it out) and a bench bag written by BagWriter.
From scratch: plain CSV tables of random numbers in random dialects (which must read back
the same numbers) and .mat files of random variables. HYDROBENCH_FUZZ_EXAMPLES raises the
number of cases (tools/fuzz_inputs.py).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
import scipy.io
import yaml
from fuzz_support import (
    JUNK_TEXT,
    fuzz_settings,
    junk_cells,
    junk_values,
    moved_line,
    outcome,
    several_byte_mutations,
)
from hypothesis import example, given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from test_fuzz_config import line_mutants, tree_mutants

from hydrobench.io.bag import BagWriter, read_bag, read_series, recover_bag
from hydrobench.io.mapping import load_mapping, parse_mapping
from hydrobench.io.measurements import (
    MeasuredRun,
    bag_info,
    inspect,
    mapping_template,
    read_measurement,
)

P_ATM = 101325.0
_WORK = Path(tempfile.mkdtemp(prefix='hb-fuzz-import-'))
atexit.register(shutil.rmtree, _WORK, True)  # one folder for all examples, gone at exit


# ---- the bases ----------------------------------------------------------------------------

def _comma(x: float) -> str:
    return repr(float(x)).replace('.', ',')


def twincat_text(n: int = 30) -> str:
    """A short TwinCAT 3 Scope export: header block, ``Name;<channel>`` pairs, 10 ms, EOF."""
    names = ['fPresCylA_bar', 'fPosCyl_mm', 'fValve2_V']
    units = ['bar (Pressure)', 'mm (Length)', 'V (Voltage)']
    k = np.arange(n)
    values = [90.0 + 0.5 * k, 800.0 - 4.0 * k, np.where(k > 5, -4.0, 0.0)]

    def row(key: str, cells: list[str]) -> str:
        return ';'.join(x for cell in cells for x in (key, cell))

    lines = ['Name;crane_lowering;', 'File;C:\\TwinCAT\\Scope\\crane_lowering.csv;',
             'Starttime of export;133589466152501234;Mittwoch, 1. Mai 2024 10:30:15',
             'Endtime of export;133589466155401234;Mittwoch, 1. Mai 2024 10:30:15', '', '',
             row('Name', names), row('Data-Type', ['REAL32'] * 3),
             row('SampleTime[ms]', ['10'] * 3), row('Unit', units), '']
    for i in range(n):
        stamp = _comma(i * 10.0).removesuffix(',0')
        lines.append(';'.join(x for j in range(3) for x in (stamp, _comma(values[j][i]))))
    lines.append('EOF')
    return '\r\n'.join(lines) + '\r\n'


TWINCAT = twincat_text()
TWINCAT_CSV = _WORK / 'crane.csv'
TWINCAT_CSV.write_text(TWINCAT, encoding='utf-8-sig')
TWINCAT_MAP_TEXT = mapping_template(TWINCAT_CSV)
TWINCAT_MAP = parse_mapping(yaml.safe_load(TWINCAT_MAP_TEXT), 'crane.yaml')

MAT_MAP = parse_mapping({'format': 'mat', 'time': {'column': 't'}, 'signals': {
    'command': {'column': 'u', 'unit': 'V'},
    'p_a': {'column': 'p', 'unit': 'bar', 'pressure': 'gauge'}}}, 'mat.yaml')


def _mat_bases() -> dict[str, bytes]:
    t = np.arange(20) * 0.01
    data = {'t': t, 'u': np.sin(t), 'p': 50.0 + t}
    bases = {}
    for fmt in ('4', '5'):
        path = _WORK / f'base_v{fmt}.mat'
        scipy.io.savemat(path, {k: v[:, None] for k, v in data.items()}, format=fmt)
        bases[f'v{fmt}'] = path.read_bytes()
    path = _WORK / 'base_v73.mat'
    with h5py.File(path, 'w', userblock_size=512) as h5:
        for name, values in data.items():
            ds = h5.create_dataset(name, data=values[None, :])
            ds.attrs['MATLAB_class'] = np.bytes_('double')
    with path.open('r+b') as f:
        f.write(b'MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .'.ljust(116)
                + b'\x00' * 8 + b'\x00\x02IM')
    bases['v73'] = path.read_bytes()
    return bases


MAT_BASES = _mat_bases()

BASE_BAG = _WORK / 'base_bag'
with BagWriter(BASE_BAG, chunk_size=1024) as _bag:
    for _i in range(120):
        _t = 1_000_000_000 + _i * 10_000_000
        _bag.write_float64('/bench/valve/command', _t, 0.01 * _i)
        _bag.write_fluid_pressure('/bench/pressure/a', _t, 1.0e6 + _i)
        _bag.write_joint_state('/bench/cylinder/joint_state', _t, 'rod', 0.1, 0.0, 0.0)
[BAG_MCAP] = BASE_BAG.glob('*.mcap')
BAG_BYTES = BAG_MCAP.read_bytes()
BAG_META = (BASE_BAG / 'metadata.yaml').read_text()


def _check_run(run: Any) -> None:
    """A run that was read holds sorted times for every signal."""
    if isinstance(run, MeasuredRun):
        for name, s in run.signals.items():
            assert len(s.times) == len(s.values), name
            assert np.all(np.diff(s.times) >= 0), name


def test_the_bases_read() -> None:
    """The unmutated files are valid and read (else every mutant below is an error)."""
    run = read_measurement(TWINCAT_CSV, TWINCAT_MAP)
    np.testing.assert_allclose(run.signals['position'].values, (800.0 - 4.0 * np.arange(30))
                               * 1e-3, rtol=1e-12)
    for name, data in MAT_BASES.items():
        path = _WORK / f'check_{name}.mat'
        path.write_bytes(data)
        run = read_measurement(path, MAT_MAP)
        np.testing.assert_allclose(run.signals['p_a'].values,
                                   (50.0 + np.arange(20) * 0.01) * 1e5 + P_ATM, rtol=1e-12)
    run = read_measurement(BASE_BAG)
    assert len(run.signals['command'].values) == 120
    assert bag_info(BASE_BAG).messages == 3 * 120


# ---- CSV -----------------------------------------------------------------------------------

@st.composite
def csv_mutants(draw: st.DrawFn) -> bytes:
    """The TwinCAT export with lines or cells deleted, duplicated, swapped or made junk."""
    lines = TWINCAT.split('\r\n')
    for _ in range(draw(st.integers(1, 5))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(['cell', 'cell', 'cell', 'drop_cell', 'add_cell', 'delete',
                                   'dup', 'swap', 'cut']))
        cells = lines[i].split(';')
        if op == 'cell':
            cells[draw(st.integers(0, len(cells) - 1))] = draw(junk_cells())
            lines[i] = ';'.join(cells)
        elif op == 'drop_cell':
            del cells[draw(st.integers(0, len(cells) - 1))]
            lines[i] = ';'.join(cells)
        elif op == 'add_cell':
            cells.insert(draw(st.integers(0, len(cells))), draw(junk_cells()))
            lines[i] = ';'.join(cells)
        elif not moved_line(draw, lines, i, op):
            lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
        if not lines:
            break
    text = '\r\n'.join(lines)
    return text.encode(draw(st.sampled_from(['utf-8', 'utf-8-sig', 'latin-1', 'utf-16'])),
                       errors='replace')


def _read_csv(data: bytes, mapping: Any = TWINCAT_MAP) -> None:
    path = _WORK / 'mutant.csv'
    path.write_bytes(data)
    names = [str(path), getattr(mapping, 'file', '')]
    _check_run(outcome(lambda: read_measurement(path, mapping), names))
    outcome(lambda: inspect(path), names)


@fuzz_settings(120)
@given(csv_mutants() | several_byte_mutations(TWINCAT.encode()))
@example(TWINCAT.replace('10,0;', 'nan;').encode())
@example(TWINCAT.replace('EOF', '1e400;1;2;3;4;5').encode())
@example(b'')
@example(b'\x00' * 40)
@example(TWINCAT.replace('133589466152501234', '13358\u00b9466152501234').encode())
@example(TWINCAT.replace('133589466152501234', '933589466152501234').encode())  # year 4559
def test_csv_mutants_read_or_name_the_file(data: bytes) -> None:
    _read_csv(data)


@st.composite
def valid_tables(draw: st.DrawFn) -> tuple[str, str, np.ndarray]:
    """(delimiter, decimal mark, columns t, u, p) of a valid plain CSV table."""
    delim = draw(st.sampled_from([',', ';', '\t', ' ']))
    decimal = draw(st.sampled_from(['.', ','] if delim != ',' else ['.']))
    n = draw(st.integers(2, 25))
    steps = draw(hnp.arrays(np.float64, n - 1, elements=st.floats(1e-3, 10.0)))
    t = np.concatenate([[draw(st.floats(-100.0, 100.0))], steps]).cumsum()
    finite = st.floats(-1e6, 1e6, allow_subnormal=False)
    u = draw(hnp.arrays(np.float64, n, elements=finite))
    p = draw(hnp.arrays(np.float64, n, elements=finite))
    return delim, decimal, np.column_stack([t, u, p])


PLAIN_MAP = parse_mapping({'time': {'column': 't', 'unit': 's'}, 'signals': {
    'command': {'column': 'u', 'unit': 'V'},
    'p_a': {'column': 'p', 'unit': 'bar', 'pressure': 'absolute'}}}, 'plain.yaml')


@fuzz_settings(100, share=0.1)
@given(valid_tables())
def test_generated_valid_csv_reads_back_its_numbers(table: tuple[str, str, np.ndarray]) -> None:
    delim, decimal, cols = table
    body = [delim.join(repr(float(x)).replace('.', decimal) for x in row) for row in cols]
    path = _WORK / 'valid.csv'
    path.write_text('\n'.join([delim.join(['t', 'u', 'p']), *body]) + '\n')
    run = read_measurement(path, PLAIN_MAP)
    np.testing.assert_allclose(run.signals['command'].times, cols[:, 0],
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(run.signals['command'].values, cols[:, 1])
    np.testing.assert_allclose(run.signals['p_a'].values, cols[:, 2] * 1e5, rtol=1e-12)


# ---- mappings ---------------------------------------------------------------------------

@fuzz_settings(60)
@given(tree_mutants(TWINCAT_MAP_TEXT) | line_mutants(TWINCAT_MAP_TEXT))
@example('signals: {p_a: {column: fPresCylA_bar, unit: 1e400 bar}}\n')
@example('signals: {p_a: {column: fPresCylA_bar, unit: bar, scale: .nan}}\n')
@example('time: {column: Name, unit: ms, offset: .inf}\nsignals: {command: {column: fValve2_V}}\n')
@example(TWINCAT_MAP_TEXT.replace('data_row: 12', 'data_row: 1000000000'))  # once 24 GB
def test_mapping_mutants_load_or_name_the_file(text: str) -> None:
    path = _WORK / 'mutant_map.yaml'
    path.write_text(text, encoding='utf-8')
    mapping = outcome(lambda: load_mapping(path), [str(path)])
    if not isinstance(mapping, Exception):
        _read_csv(TWINCAT.encode('utf-8'), mapping)


@fuzz_settings(100, share=0.1)
@given(st.dictionaries(st.sampled_from(['format', 'time', 'signals', 'csv', 'actuator', 'x']),
                       junk_values(), max_size=4))
@example({'time': {'\n': None}})  # a key with a newline: once a two-line error
def test_mappings_from_scratch_load_or_name_the_file(raw: dict) -> None:
    outcome(lambda: parse_mapping(raw, 'scratch.yaml'), ['scratch.yaml'])


# ---- .mat ------------------------------------------------------------------------------------

def _read_mat(data: bytes) -> None:
    path = _WORK / 'mutant.mat'
    path.write_bytes(data)
    _check_run(outcome(lambda: read_measurement(path, MAT_MAP), [str(path), 'mat.yaml']))


@st.composite
def mat_mutants(draw: st.DrawFn) -> bytes:
    return draw(several_byte_mutations(MAT_BASES[draw(st.sampled_from(sorted(MAT_BASES)))]))


@fuzz_settings(120)
@given(mat_mutants())
@example(MAT_BASES['v5'][:200])
@example(MAT_BASES['v73'][:600])
@example(MAT_BASES['v5'][:143] + b'\x00\x00' + MAT_BASES['v5'][145:])  # UnboundLocalError
@example(MAT_BASES['v5'][:173] + MAT_BASES['v5'][105:])  # scipy's reader: segfault
def test_mat_mutants_read_or_name_the_file(data: bytes) -> None:
    _read_mat(data)


_MAT_DTYPES = st.sampled_from([np.float64, np.float32, np.int8, np.int64, np.uint16,
                               np.complex128, np.bool_])


@st.composite
def mat_variables(draw: st.DrawFn) -> dict[str, Any]:
    """Variables t, u, p (and others) of random dtype, shape and values, or text."""
    names = draw(st.lists(st.sampled_from(['t', 'u', 'p', 'q', 'data']), min_size=1,
                          max_size=4, unique=True))
    out: dict[str, Any] = {}
    for name in names:
        if draw(st.integers(0, 9)) == 0:
            out[name] = draw(st.text(max_size=5))
            continue
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6))
        out[name] = draw(hnp.arrays(draw(_MAT_DTYPES), shape))
    return out


@fuzz_settings(100, share=0.1)
@given(mat_variables(), st.sampled_from(['4', '5']))
def test_mat_files_from_scratch_read_or_name_the_file(variables: dict, fmt: str) -> None:
    path = _WORK / 'scratch.mat'
    try:
        scipy.io.savemat(path, variables, format=fmt)
    except (ValueError, TypeError):  # what scipy cannot write (complex, text in v4)
        return
    _read_mat(path.read_bytes())


# ---- bags ----------------------------------------------------------------------------------

def _read_bag(mcap: bytes, meta: str | None) -> None:
    bag = _WORK / 'mutant_bag'
    shutil.rmtree(bag, ignore_errors=True)
    bag.mkdir()
    (bag / BAG_MCAP.name).write_bytes(mcap)
    if meta is not None:
        (bag / 'metadata.yaml').write_text(meta, encoding='utf-8')
    names = [str(bag)]
    _check_run(outcome(lambda: read_measurement(bag), names))
    outcome(lambda: bag_info(bag), names)
    outcome(lambda: sum(1 for _ in read_bag(bag)), names)
    outcome(lambda: read_series(bag, '/bench/pressure/a'), names)
    recovered = _WORK / 'recovered_bag'
    shutil.rmtree(recovered, ignore_errors=True)
    if outcome(lambda: recover_bag(bag, recovered), names) is not None:
        _check_run(outcome(lambda: read_measurement(recovered), [str(recovered)]))
    bare = _WORK / 'mutant.mcap'
    bare.write_bytes(mcap)
    _check_run(outcome(lambda: read_measurement(bare), [str(bare)]))


@fuzz_settings(60)
@given(several_byte_mutations(BAG_BYTES),
       st.one_of(st.just(BAG_META), st.none(), line_mutants(BAG_META)))
@example(BAG_BYTES[:len(BAG_BYTES) // 2], BAG_META)
@example(BAG_BYTES[:36366] + BAG_BYTES[36367:], BAG_META)  # a channel record of no bytes
@example(BAG_BYTES[:1456] + bytes([BAG_BYTES[1456] ^ 2]) + BAG_BYTES[1457:],
         BAG_META)  # a message index whose size cuts an entry
@example(BAG_BYTES[:25] + b'\x89MCAP0\r\n\x01\x1a' + bytes(7) + b'\x04' + BAG_BYTES[26:32]
         + b'2' + BAG_BYTES[37:], BAG_META.replace(  # read_series: a topic of no type
             'type: sensor_msgs/msg/FluidPressure', 'type: ', 1))
@example(BAG_BYTES, BAG_META.replace('message_count: 120', 'message_count: -1'))
def test_bag_mutants_read_or_name_the_bag(mcap: bytes, meta: str | None) -> None:
    _read_bag(mcap, meta)


@fuzz_settings(20, share=0.1)
@given(st.sampled_from(JUNK_TEXT) | st.text(max_size=40))
def test_bag_metadata_values_read_or_name_the_bag(junk: str) -> None:
    _read_bag(BAG_BYTES, BAG_META.replace('120', junk, 1))


def test_a_bag_message_that_cannot_be_decoded_is_left_out_and_said() -> None:
    """A foreign publisher's bytes recorded as a Float64 (a sound header, 2 bytes of data;
    found by the live burst of test/test_fuzz_commands.py): once the whole import failed."""
    bag = _WORK / 'short_message_bag'
    shutil.rmtree(bag, ignore_errors=True)
    with BagWriter(bag) as writer:
        for i in range(10):
            t = 1_000_000_000 + i * 10_000_000
            if i == 4:
                writer.write_raw('/bench/valve/command', 'std_msgs/msg/Float64', t,
                                 b'\x00\x01\x00\x00\x01\x02')
            else:
                writer.write_float64('/bench/valve/command', t, 0.5 * i)
            writer.write_fluid_pressure('/bench/pressure/a', t, 1.0e6 + i)
    run = read_measurement(bag)
    np.testing.assert_array_equal(run.signals['command'].values,
                                  [0.5 * i for i in range(10) if i != 4])
    np.testing.assert_allclose(run.signals['command'].times,
                               [0.01 * i for i in range(10) if i != 4], atol=1e-12)
    assert len(run.signals['p_a'].values) == 10
    (warning,) = run.warnings
    assert 'left out 1 /bench/valve/command message(s)' in warning and str(bag) in warning


# ---- through the commands ------------------------------------------------------------------

def _command(argv: list[str], capsys: pytest.CaptureFixture[str], names: list[str]) -> None:
    """``hydrobench ARGV`` exits 0, or 2 with one ``hydrobench: error:`` line naming one of
    ``names`` (what the user sees: no traceback)."""
    from hydrobench.cli.main import main

    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 2), (code, err)
    if code == 2:
        lines = [line for line in err.splitlines() if line.startswith('hydrobench: error: ')]
        assert len(lines) == 1 and 'Traceback' not in err, err
        assert any(n in lines[0] for n in names), err


TWINCAT_MAP_FILE = _WORK / 'crane.yaml'
TWINCAT_MAP_FILE.write_text(TWINCAT_MAP_TEXT, encoding='utf-8')


@fuzz_settings(40, share=0.05)
@given(data=csv_mutants())
def test_csv_mutants_through_the_import_command(data: bytes,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = _WORK / 'command.csv'
    path.write_bytes(data)
    _command(['import', str(path), '--map', str(TWINCAT_MAP_FILE), '-o', str(_WORK / 'out'),
              '--overwrite', '--quiet'], capsys, [str(path), str(TWINCAT_MAP_FILE)])


@fuzz_settings(40, share=0.05)
@given(mcap=several_byte_mutations(BAG_BYTES))
def test_bag_mutants_through_the_info_command(mcap: bytes,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    bare = _WORK / 'command.mcap'
    bare.write_bytes(mcap)
    _command(['info', str(bare)], capsys, [str(bare)])
