"""``hydrobench info``: topics, types, counts, duration, start and end, like ros2 bag info."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hydrobench.io.bag import BagWriter
from hydrobench.io.measurements import bag_info

T0 = 1_714_557_600_250_000_000  # 2024-05-01 10:00:00.25 UTC


@pytest.fixture()
def hydrobench(monkeypatch: pytest.MonkeyPatch):  # noqa: ANN201
    """``hydrobench.cli.main.main`` with the data subcommands registered."""
    from hydrobench.cli import main as cli

    return cli.main


def _bag(path: Path, n: int = 2000, chunk: int = 8192) -> None:
    with BagWriter(path, chunk_size=chunk) as bag:
        for i in range(n):
            t = T0 + i * 1_000_000
            bag.write_float64('/bench/valve/command', t, 0.0)
            if i % 2 == 0:
                bag.write_fluid_pressure('/bench/pressure/a', t, 1e5)
            if i % 4 == 0:
                bag.write_joint_state('/bench/cylinder/joint_state', t, 'piston', 0.1, 0.0, 0.0)


EXPECTED = [('/bench/cylinder/joint_state', 'sensor_msgs/msg/JointState', 500, 'cdr'),
            ('/bench/pressure/a', 'sensor_msgs/msg/FluidPressure', 1000, 'cdr'),
            ('/bench/valve/command', 'std_msgs/msg/Float64', 2000, 'cdr')]


def test_info_text_and_json(tmp_path: Path, hydrobench,
                            capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'run'
    _bag(bag)
    assert hydrobench(['info', str(bag)]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0] == 'Files:             run.mcap'
    assert lines[2] == 'Storage id:        mcap'
    assert lines[3] == 'Duration:          1.999000000s'
    assert lines[4] == ('Start:             May 01 2024 10:00:00.250000000 UTC '
                        '(1714557600.250000000)')
    assert lines[5] == ('End:               May 01 2024 10:00:02.249000000 UTC '
                        '(1714557602.249000000)')
    assert lines[6] == 'Messages:          3500'
    assert lines[7].startswith('Topic information: Topic: /bench/cylinder/joint_state | Type: '
                               'sensor_msgs/msg/JointState    | Count: 500 | Serialization')
    assert 'Topic: /bench/valve/command        | Type: std_msgs/msg/Float64          | ' \
           'Count: 2000 |' in text
    assert hydrobench(['info', str(bag), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['messages'] == 3500 and doc['start_ns'] == T0
    assert doc['duration_s'] == pytest.approx(1.999)
    assert [(t['name'], t['type'], t['count'], t['serialization_format'])
            for t in doc['topics']] == EXPECTED


@pytest.mark.parametrize('variant', ['directory', 'bare mcap', 'no metadata', 'no summary'])
def test_info_sources_agree(tmp_path: Path, variant: str) -> None:
    bag = tmp_path / 'run'
    _bag(bag)
    [mcap] = bag.glob('*.mcap')
    target: Path = bag
    if variant == 'bare mcap':
        lone = tmp_path / 'lone.mcap'
        lone.write_bytes(mcap.read_bytes())
        target = lone
    elif variant == 'no metadata':
        (bag / 'metadata.yaml').unlink()
    elif variant == 'no summary':
        (bag / 'metadata.yaml').unlink()
        # Cut after the last chunk, as a writer killed after its last flush leaves it.
        from mcap.reader import make_reader

        with mcap.open('rb') as f:
            summary = make_reader(f).get_summary()
            assert summary is not None
            end = max(ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes)
        mcap.write_bytes(mcap.read_bytes()[:end])
    info = bag_info(target)
    assert info.topics == EXPECTED
    assert info.messages == 3500
    assert (info.start_ns, info.end_ns) == (T0, T0 + 1_999_000_000)
    if variant in ('no metadata', 'no summary'):
        assert info.notes


def test_info_of_a_truncated_bag_says_what_is_lost(tmp_path: Path, hydrobench,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'run'
    _bag(bag)
    [mcap] = bag.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 2 // 3])
    assert hydrobench(['info', str(bag)]) == 0
    text = capsys.readouterr().out
    assert 'Note:' in text and 'truncated' in text and 'of 3500 messages lost' in text
    info = bag_info(bag)
    assert 0 < info.messages < 3500


def test_info_errors(tmp_path: Path, hydrobench, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / 'notes.txt'
    text.write_text('hello')
    for target, fragment in ((text, 'not a bag'), (tmp_path / 'missing', 'no such bag'),
                             (tmp_path, 'not a bag')):
        assert hydrobench(['info', str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith('hydrobench: error: ') and fragment in err, err
        assert 'Traceback' not in err
