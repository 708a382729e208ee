"""Bad files and bad mappings: one clear error naming the file (exit 2, no traceback), or,
for a truncated MCAP, a partial read that says how much was lost."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from hydrobench.config.errors import ConfigError
from hydrobench.io.bag import BagWriter
from hydrobench.io.mapping import parse_mapping
from hydrobench.io.measurements import MeasurementError, bag_info, read_measurement
from hydrobench.model.errors import HydrobenchError


@pytest.fixture()
def hydrobench(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN201
    """``hydrobench.cli.main.main`` with the data subcommands registered."""
    from hydrobench.cli import main as cli

    return cli.main


@pytest.fixture()
def fails(hydrobench, capsys: pytest.CaptureFixture[str]):  # noqa: ANN201
    """Run the CLI expecting exit 2 and one error line containing every fragment."""

    def check(argv: list[str], *fragments: str) -> str:
        code = hydrobench([str(a) for a in argv])
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.startswith('hydrobench: error: '), err
        assert 'Traceback' not in err
        for fragment in fragments:
            assert fragment in err, (fragment, err)
        return err

    return check


def _mapping(tmp_path: Path, data: dict, name: str = 'map.yaml') -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


CSV_MAP = {'time': {'column': 't'},
           'signals': {'p_a': {'column': 'pA', 'unit': 'bar', 'pressure': 'gauge'}}}


def _csv(tmp_path: Path, text: str, name: str = 'm.csv') -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_empty_and_blank_files(tmp_path: Path, fails) -> None:
    m = _mapping(tmp_path, CSV_MAP)
    for text in ('', '\n \n\n'):
        csv = _csv(tmp_path, text)
        fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], str(csv), 'the file is empty')
    only_comments = _csv(tmp_path, '# nothing\n# here\n')
    fails(['import', only_comments, '--map', m, '-o', tmp_path / 'b'], str(only_comments),
          'no data lines')
    header_only = _csv(tmp_path, 't;pA\n')
    fails(['import', header_only, '--map', m, '-o', tmp_path / 'b'], 'no rows of numbers')


def test_wrong_delimiter(tmp_path: Path, fails) -> None:
    csv = _csv(tmp_path, 't;pA\n' + ''.join(f'0,{i:03d};1,{i}\n' for i in range(20)))
    m = _mapping(tmp_path, {**CSV_MAP, 'csv': {'delimiter': ','}})
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], str(csv), "delimiter ','",
          "looks ';'-separated with decimal ','")
    dots = _csv(tmp_path, 't;pA\n' + ''.join(f'0.{i:03d};1.{i}\n' for i in range(20)), 'd.csv')
    m = _mapping(tmp_path, {**CSV_MAP, 'csv': {'delimiter': 'tab'}})
    fails(['import', dots, '--map', m, '-o', tmp_path / 'b'], str(dots), 'delimiter tab')


def test_missing_column_and_misnamed_time(tmp_path: Path, fails) -> None:
    csv = _csv(tmp_path, 't,pA,pB\n' + ''.join(f'{i},{i},{i}\n' for i in range(10)))
    m = _mapping(tmp_path, {'time': {'column': 't'}, 'signals': {
        'p_a': {'column': 'pC', 'unit': 'bar', 'pressure': 'gauge'}}})
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], str(csv), "no column 'pC'",
          'signals.p_a', "columns: 't', 'pA', 'pB'")
    m = _mapping(tmp_path, {'time': {'column': 'time'}, 'signals': CSV_MAP['signals']})
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], "no column 'time'", ': time')
    m = _mapping(tmp_path, {'signals': CSV_MAP['signals']})
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], 'say where the time is')
    m = _mapping(tmp_path, {'time': {'index': 9}, 'signals': CSV_MAP['signals']})
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], 'has 3 columns', 'column 9')


def test_non_numeric_cells(tmp_path: Path, fails) -> None:
    rows = [f'{i * 0.001};{i}' for i in range(200)]
    rows[120] = '0.120;n/a'
    csv = _csv(tmp_path, 't;pA\n' + '\n'.join(rows) + '\n')
    m = _mapping(tmp_path, CSV_MAP)
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], str(csv), 'line 122',
          "column 'pA'", "'n/a' is not a number")
    rows[120] = '0.120;1;2'
    _csv(tmp_path, 't;pA\n' + '\n'.join(rows) + '\n')
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], 'line 122 has 3 fields',
          'the data has 2')
    rows[120] = '0.120;1,5'
    _csv(tmp_path, 't;pA\n' + '\n'.join(rows) + '\n')
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], 'line 122', 'decimal comma?')


def test_time_problems(tmp_path: Path, fails) -> None:
    m = _mapping(tmp_path, CSV_MAP)
    back = _csv(tmp_path, 't,pA\n0,1\n1,1\n2,1\n1.5,1\n3,1\n4,1\n5,1\n6,1\n')
    fails(['import', back, '--map', m, '-o', tmp_path / 'b'], 'goes backwards at line 5')
    negative = _csv(tmp_path, 't,pA\n-1,1\n0,1\n1,1\n2,1\n3,1\n4,1\n5,1\n', 'n.csv')
    fails(['import', negative, '--map', m, '-o', tmp_path / 'b'], 'negative times',
          'time.offset')
    twice = _csv(tmp_path, 't;pA;x;pA\n' + '0;1;0;2\n' * 6, 'twice.csv')
    fails(['import', twice, '--map', m, '-o', tmp_path / 'b'], "column name 'pA' appears 2 "
          'times', 'add index')


def test_not_text_and_no_mapping(tmp_path: Path, fails) -> None:
    binary = tmp_path / 'x.csv'
    binary.write_bytes(os.urandom(512) + b'\x00' * 16)
    fails(['import', binary, '--map', _mapping(tmp_path, CSV_MAP), '-o', tmp_path / 'b'],
          str(binary), 'binary data')
    csv = _csv(tmp_path, 't,pA\n0,1\n1,2\n2,3\n3,4\n4,5\n5,6\n')
    fails(['import', csv, '-o', tmp_path / 'b'], 'needs a mapping', '--print-map')
    fails(['import', tmp_path / 'missing.csv', '--map', _mapping(tmp_path, CSV_MAP), '-o',
           tmp_path / 'b'], 'missing.csv', 'not found')
    fails(['import', csv, '--map', _mapping(tmp_path, CSV_MAP)], '-o/--output')


@pytest.mark.parametrize(('mapping', 'fragments'), [
    ({'signals': {'p_x': {'column': 'a', 'unit': 'bar'}}},
     ('signals.p_x', 'unknown bench signal', 'did you mean', 'p_a, p_b')),
    ({'signals': {'p_a': {'column': 'a', 'unit': 'mm', 'pressure': 'gauge'}}},
     ('signals.p_a.unit', "'mm' measures a length", 'is a pressure')),
    ({'signals': {'p_a': {'column': 'a', 'unit': 'bar'}}},
     ('signals.p_a.pressure', 'gauge or absolute')),
    ({'signals': {'position': {'column': 'x'}}}, ('signals.position.unit', 'missing')),
    ({'signals': {'position': {'column': 'x', 'unit': 'mmm'}}},
     ('signals.position.unit', "unknown unit 'mmm'", "did you mean 'mm'")),
    ({'signals': {'command': {'column': 'u', 'unit': '%'}}},
     ('signals.command.unit', "'%' measures a ratio", 'scale')),
    ({'signals': {'command': {'column': 'u', 'unit': 'V', 'scale': {'from': [5, 5],
                                                                    'to': [0, 10]}}}},
     ('signals.command.scale', 'must differ')),
    ({'signals': {'command': {'column': 'u', 'unit': 'V', 'scale': {'gain': 'x'}}}},
     ('signals.command.scale', 'gain must be a plain number')),
    ({'signals': {'command': {'column': 'u', 'topic': '/u', 'unit': 'V'}}},
     ('signals.command', 'either column/index')),
    ({'signals': {'velocity': {'column': 'v', 'unit': 'rpm'}}},
     ('signals.velocity.unit', 'is the actuator right?')),
    ({'time': {'unit': 'bar'}, 'signals': {}}, ('time.unit', 'expected a time unit')),
    ({'format': 'xls'}, ('format', 'invalid choice')),
    ({'signals': {'p_a': 'pA'}}, ('signals.p_a.unit', 'missing')),
    ({'signals': [1, 2]}, ('signals', 'expected a mapping')),
    ({'colums': {}}, ('colums', 'unknown key')),
])
def test_mapping_errors_name_file_and_key(tmp_path: Path, fails, mapping: dict,
                                          fragments: tuple[str, ...]) -> None:
    csv = _csv(tmp_path, 't,a\n0,1\n1,2\n2,3\n3,4\n4,5\n5,6\n')
    m = _mapping(tmp_path, mapping)
    fails(['import', csv, '--map', m, '-o', tmp_path / 'b'], str(m), *fragments)


def test_mapping_yaml_syntax_and_missing_file(tmp_path: Path, fails) -> None:
    csv = _csv(tmp_path, 't,a\n0,1\n1,2\n2,3\n3,4\n4,5\n5,6\n')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('signals: {p_a: [\n')
    fails(['import', csv, '--map', bad, '-o', tmp_path / 'b'], str(bad), 'YAML syntax error')
    fails(['import', csv, '--map', tmp_path / 'nope.yaml', '-o', tmp_path / 'b'], 'nope.yaml',
          'file not found')
    assert issubclass(MeasurementError, HydrobenchError)
    with pytest.raises(ConfigError):
        parse_mapping({'signals': {'p_a': {'column': 3, 'unit': 'bar'}}}, 'x.yaml')


def test_corrupt_mat_files(tmp_path: Path, fails) -> None:
    m = _mapping(tmp_path, {'format': 'mat', 'time': {'column': 't'},
                            'signals': {'command': {'column': 'u', 'unit': 'V'}}})
    junk = tmp_path / 'junk.mat'
    junk.write_bytes(b'MATLAB 5.0 MAT-file'.ljust(128, b' ') + os.urandom(300))
    fails(['import', junk, '--map', m, '-o', tmp_path / 'b'], str(junk),
          'not a readable MATLAB file')
    empty = tmp_path / 'empty.mat'
    empty.write_bytes(b'')
    fails(['import', empty, '--map', m, '-o', tmp_path / 'b'], str(empty), 'empty')
    h5 = tmp_path / 'cut.mat'
    with h5py.File(h5, 'w', userblock_size=512) as f:
        f.create_dataset('t', data=np.arange(1000.0)[None, :])
    h5.write_bytes(h5.read_bytes()[:1500])
    fails(['import', h5, '--map', m, '-o', tmp_path / 'b'], str(h5), 'v7.3')
    import scipy.io

    good = tmp_path / 'good.mat'
    scipy.io.savemat(good, {'t': np.arange(10.0), 'y': np.arange(10.0)})
    fails(['import', good, '--map', m, '-o', tmp_path / 'b'], str(good),
          "no numeric variable 'u'", "'t', 'y'")


def _bag(path: Path, n: int = 3000, chunk: int = 4096) -> None:
    with BagWriter(path, chunk_size=chunk) as bag:
        for i in range(n):
            t = i * 1_000_000
            bag.write_float64('/bench/valve/command', t, 0.001 * i)
            bag.write_fluid_pressure('/bench/pressure/a', t, 1.0e6 + i)


def test_truncated_mcap_is_read_as_far_as_intact(tmp_path: Path, hydrobench,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'cut'
    _bag(bag)
    [mcap] = bag.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    run = read_measurement(bag)
    n = len(run.signals['command'])
    assert 0 < n < 3000
    np.testing.assert_array_equal(run.signals['command'].values, 0.001 * np.arange(n))
    [note] = run.notes
    assert str(mcap) in note and 'truncated' in note and 'messages lost' in note
    assert f'of {6000} messages lost' in note
    assert hydrobench(['import', str(bag), '-o', str(tmp_path / 'rescued')]) == 0
    err = capsys.readouterr().err
    assert 'note:' in err and 'messages lost' in err
    assert len(read_measurement(tmp_path / 'rescued').signals['p_a']) >= n - 1
    info = bag_info(bag)
    assert info.messages < 6000 and any('lost' in x for x in info.notes)
    # A killed writer: no metadata.yaml, no summary; still readable up to the last chunk.
    (bag / 'metadata.yaml').unlink()
    assert len(read_measurement(bag).signals['command']) == n
    # Nothing readable at all.
    mcap.write_bytes(data[:8] + os.urandom(64))
    with pytest.raises(MeasurementError, match='nothing readable'):
        read_measurement(mcap)


def test_mcap_of_another_profile(tmp_path: Path, fails) -> None:
    from mcap.writer import Writer

    ros1 = tmp_path / 'ros1.mcap'
    with ros1.open('wb') as f:
        w = Writer(f)
        w.start(profile='ros1', library='test')
        sid = w.register_schema('std_msgs/Float64', 'ros1msg', b'float64 data')
        cid = w.register_channel('/bench/valve/command', 'ros1', sid)
        w.add_message(cid, log_time=1, data=b'\x00' * 8, publish_time=1)
        w.finish()
    fails(['import', ros1, '-o', tmp_path / 'b'], str(ros1), "profile 'ros1'", 'ROS 2')
    fails(['info', ros1], "profile 'ros1'")
    foxglove = tmp_path / 'json.mcap'
    with foxglove.open('wb') as f:
        w = Writer(f)
        w.start(profile='', library='test')
        sid = w.register_schema('Cmd', 'jsonschema', b'{}')
        cid = w.register_channel('/rig/u', 'json', sid)
        w.add_message(cid, log_time=1, data=b'{"v": 1}', publish_time=1)
        w.finish()
    m = _mapping(tmp_path, {'format': 'bag', 'signals': {'command': {'topic': '/rig/u',
                                                                      'field': 'v'}}})
    fails(['import', foxglove, '--map', m, '-o', tmp_path / 'b'], str(foxglove),
          "encoded 'json'")
    fails(['import', foxglove, '-o', tmp_path / 'b'], 'none of the bench topics', '/rig/u')


def test_bag_mapping_errors(tmp_path: Path, fails) -> None:
    bag = tmp_path / 'bag'
    _bag(bag, n=10)
    m = _mapping(tmp_path, {'format': 'bag', 'signals': {'p_b': {'topic': '/bench/pressure/b'}}})
    fails(['import', bag, '--map', m, '-o', tmp_path / 'b'], 'no topic /bench/pressure/b',
          '/bench/pressure/a')
    m = _mapping(tmp_path, {'format': 'bag', 'signals': {'command': {
        'topic': '/bench/valve/command', 'field': 'nope'}}})
    fails(['import', bag, '--map', m, '-o', tmp_path / 'b'], "has no field 'nope'")
    m = _mapping(tmp_path, {'signals': {'command': {'column': 'u', 'unit': 'V'}}})
    fails(['import', bag, '--map', m, '-o', tmp_path / 'b'], 'is a bag', 'use topic')
    (tmp_path / 'out').mkdir()
    (tmp_path / 'out' / 'keep.txt').write_text('x')
    fails(['import', bag, '-o', tmp_path / 'out', '--overwrite'], 'not a bag')
