"""Nothing recorded is lost, whatever dies: the kill matrix.

Each node (plant, signal, controller, recorder; the one process of a composed run; a
foreign controller) is SIGKILLed at start-up (before tick 0), mid-run and during the
shutdown (after the plant's last tick), and the run itself gets SIGINT or SIGTERM, in each
mode (real time, lockstep, composed). Every case ends with a bag that opens in rosbags
with its metadata (closed by the recorder, or rebuilt by the launcher from the chunks a
killed recorder left, with a line saying what was lost), or with no bag and a line saying
so when the recorder died before its bag was open (tick 0 waits for it, so no tick ran);
and with an exit status and a line naming what happened.

The cases run in three launcher processes, one per mode, side by side
(test/graph_kill_probe.py); each test checks one case's outcome.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from test_graph_support import BENCH, POSITION_SERVO

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).with_name('graph_kill_probe.py')
PHASES = ('startup', 'mid', 'shutdown')
NODES = {'realtime': ('plant', 'signal', 'controller', 'recorder', 'external'),
         'lockstep': ('plant', 'signal', 'controller', 'recorder', 'external'),
         'composed': ('graph', 'external')}
RUN_SIGNALS = (('SIGINT', 'startup'), ('SIGINT', 'mid'), ('SIGTERM', 'mid'),
               ('SIGTERM', 'shutdown'))


def _cases() -> list[dict[str, str]]:
    cases = []
    for mode, victims in NODES.items():
        for victim in victims:
            cases += [{'id': f'{mode}-{victim}-{phase}', 'mode': mode, 'victim': victim,
                       'phase': phase} for phase in PHASES]
        cases += [{'id': f'{mode}-run-{sig}-{phase}', 'mode': mode, 'victim': 'run',
                   'phase': phase, 'signal': sig} for sig, phase in RUN_SIGNALS]
    return cases


CASES = _cases()


@pytest.fixture(scope='module')
def matrix(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Every case's outcome (the probe's JSON line), the three modes run side by side,
    each in a DDS domain of its own."""
    root = tmp_path_factory.mktemp('kill_matrix')
    long, short = root / 'long.yaml', root / 'short.yaml'
    long.write_text(POSITION_SERVO.format(bench=BENCH, duration=600.0))
    short.write_text(POSITION_SERVO.format(bench=BENCH, duration=1.5))
    probes = []
    for offset, mode in enumerate(NODES):
        cases = root / f'{mode}.json'
        cases.write_text(json.dumps([c for c in CASES if c['mode'] == mode]))
        env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
               'ROS_DOMAIN_ID': str(20 + (os.getpid() * 7 + 40 + offset) % 80)}
        env.pop('ROS_STATIC_PEERS', None)
        out = root / mode
        out.mkdir()
        probes.append(subprocess.Popen(
            [sys.executable, str(PROBE), str(cases), str(out), str(long), str(short)],
            env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results: dict[str, Any] = {}
    for probe, mode in zip(probes, NODES, strict=True):
        out, err = probe.communicate(timeout=600)
        for line in out.splitlines():
            if line.startswith('{'):
                result = json.loads(line)
                result['dir'] = root / mode / result['id']
                results[result['id']] = result
        results[f'{mode}-stderr'] = err[-3000:]
    (root / 'results.json').write_text(json.dumps(results, default=str, indent=1))
    return results


def _bag_counts(bag: Path) -> tuple[int, dict[str, int]]:
    """Messages read and the metadata's count per topic of a bag, opened in rosbags."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        read = sum(1 for _ in reader.messages())
    return read, counts


def _which(result: dict[str, Any], codes: dict[str, int], expected: set[int]) -> str:
    """The nodes that did not stop in order, with their statuses and their logs' ends."""
    lines = [f"{result['id']}: {result.get('outcome')} ({result.get('message')}); "
             f"stopped {result.get('stop_s')} s after the strike"]
    for name, code in codes.items():
        if code not in expected:
            log = result['dir'] / 'logs' / f'{name}.log'
            tail = log.read_text(errors='replace')[-1500:] if log.exists() else '(no log)'
            lines.append(f'--- {name} exited with {code}; its log ends:\n{tail}')
    return '\n'.join(lines)


@pytest.mark.parametrize('case', CASES, ids=[c['id'] for c in CASES])
def test_whatever_dies_the_bag_is_whole_and_the_run_says_what_happened(
        ros_env: dict[str, str], matrix: dict[str, Any], case: dict[str, str]) -> None:
    result = matrix.get(case['id'])
    assert result is not None, matrix.get(f"{case['mode']}-stderr")
    mode, victim, phase = case['mode'], case['victim'], case['phase']
    struck, log = result['struck'], result['plant_log']
    assert struck is not None, f'the phase was never reached: {result}'
    killed = struck['alive'] and phase != 'shutdown'
    notes = result['notes']
    codes = result['codes']
    # the run's status and the line naming what happened
    # at start-up a node may have had no node yet to stop (SIGINT while it imported: 130,
    # KeyboardInterrupt's status; a recorder then leaves no bag, and no tick ran)
    stopped = {0, 130} if phase == 'startup' else {0}
    if victim == 'run':
        assert result['outcome'] == 'interrupted', result
        assert set(codes.values()) <= stopped, _which(result, codes, stopped)  # in order
    elif victim == 'external':
        assert result['outcome'] == 'ok', result  # a foreign node is not the graph's
        if killed:  # the plant says it lost its commands
            lost = 'no valve command' if mode == 'realtime' else 'lockstep: no command'
            assert lost in log, log
    else:
        name = 'the composed graph (one process)' if victim == 'graph' else victim
        if killed:
            assert result['outcome'] == 'error', result
            assert result['message'].startswith(f'{name} exited with status -9'), result
        else:  # after the last tick: it may have ended already, or named if it had not
            assert result['outcome'] == 'ok' or result['message'].startswith(
                f'{name} exited with status -9'), result
        key = 'plant' if victim == 'graph' else victim
        others = {n: c for n, c in codes.items() if n != key}
        assert set(others.values()) <= stopped, _which(result, others, stopped)
    # the bag: closed, or rebuilt with a line saying what was lost, or none before tick 0
    bag = result['dir'] / 'bag'
    recorder_died = victim in ('recorder', 'graph') or codes.get('recorder') == 130
    if any(n.startswith('no bag at') for n in notes):
        assert recorder_died and 'graph connected: tick 0' not in log, result
        return
    assert (bag / 'metadata.yaml').is_file(), result
    read, counts = _bag_counts(bag)
    assert read == sum(counts.values())
    if notes:
        assert recorder_died, notes
        assert len(notes) == 1 and 'rebuilt from the chunks on disk' in notes[0], notes
        assert f'{read} messages' in notes[0] and 'is lost' in notes[0], notes
    else:
        recorder_log = result['dir'] / 'logs' / ('graph.log' if mode == 'composed'
                                                 else 'recorder.log')
        assert 'closed ' in recorder_log.read_text(), result
    if phase == 'mid' and not recorder_died:
        assert counts.get('/bench/cylinder/joint_state', 0) > 0, counts
