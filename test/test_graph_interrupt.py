"""Ctrl-C (SIGINT) or SIGTERM to `hydrobench run` mid-run: every node stops, the bag is closed.

The launcher is started as a user would start it, in its own session so that the test
signals it alone (a terminal's Ctrl-C reaches the launcher; the nodes run in sessions of
their own and are stopped by it, in order).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from test_graph_support import BENCH, POSITION_SERVO, dump_logs, wait_for_log

pytestmark = pytest.mark.ros

JOINT = '/bench/cylinder/joint_state'


def _processes_with(text: str) -> list[int]:
    """Pids of live processes whose command line or environment mentions ``text``."""
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            state = (entry / 'stat').read_text().rsplit(')', 1)[1].split()[0]
            blob = (entry / 'cmdline').read_bytes() + (entry / 'environ').read_bytes()
        except OSError:
            continue
        if state != 'Z' and text.encode() in blob:
            found.append(int(entry.name))
    return found


@pytest.mark.parametrize(('mode', 'signum'), [('realtime', signal.SIGINT),
                                              ('lockstep', signal.SIGTERM)])
def test_interrupted_run_stops_every_node_and_closes_the_bag(
    ros_env: dict[str, str], tmp_path: Path, mode: str, signum: int
) -> None:
    from rosbags.highlevel import AnyReader

    scenario = tmp_path / 'long_servo.yaml'
    scenario.write_text(POSITION_SERVO.format(bench=BENCH, duration=600.0))
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    marker = f'HYDROBENCH_TEST_RUN={tmp_path.name}'
    env = {**os.environ, 'HYDROBENCH_TEST_RUN': tmp_path.name}
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'hydrobench.cli.main', 'run', str(scenario), '-o', str(bag),
         f'--{mode}', '--log-dir', str(logs), '--json'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        wait_for_log(logs / 'plant.log', 'graph connected: tick 0')
        time.sleep(1.5)
        assert launcher.poll() is None, 'the 600 s scenario ended early'
        assert len(_processes_with(marker)) >= 5  # the launcher and its four nodes
        launcher.send_signal(signum)
        out, err = launcher.communicate(timeout=60)
    except Exception as exc:
        launcher.kill()
        raise AssertionError(f'{exc}\n{dump_logs(logs)}') from exc
    assert launcher.returncode == 130, f'{err}\n{dump_logs(logs)}'
    summary = yaml.safe_load(out)
    assert summary['interrupted'] is True
    # every node ended on its SIGINT (status 0), none killed, none left running
    assert set(summary['exit'].values()) == {0}, summary
    assert set(summary['exit']) == {'plant', 'signal', 'controller', 'recorder'}
    assert _processes_with(marker) == []
    # the bag is complete: metadata written, readable by rosbags, counts consistent
    assert (bag / 'metadata.yaml').exists()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        read = sum(1 for _ in reader.messages())
    assert read == meta['message_count'] == sum(counts.values())
    ticks = counts[JOINT]
    assert ticks > 500  # more than half a second of 1 kHz ticks was recorded
    # the plant's sensors were recorded tick by tick up to the stop: each sensor topic
    # holds as many messages as the joint state, give or take the last tick in flight
    for topic in ('/bench/pressure/a', '/bench/pressure/b', '/bench/valve/spool'):
        assert abs(counts[topic] - ticks) <= 2, counts
    assert 'closed' in (logs / 'recorder.log').read_text()


def test_composed_run_interrupted_while_starting_closes_the_bag(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    """SIGINT to `hydrobench run --composed` while the plant is still being built (the
    recorder already has its bag open): no traceback, the bag is complete and empty."""
    from rosbags.highlevel import AnyReader

    scenario = tmp_path / 'long_servo.yaml'
    scenario.write_text(POSITION_SERVO.format(bench=BENCH, duration=600.0))
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    launcher = subprocess.Popen(
        [sys.executable, '-m', 'hydrobench.cli.main', 'run', str(scenario), '-o', str(bag),
         '--lockstep', '--composed', '--log-dir', str(logs), '--json'],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_log(logs / 'graph.log', 'recording')
        plant_up = 'graph connected' in (logs / 'graph.log').read_text()
        launcher.send_signal(signal.SIGINT)
        out, err = launcher.communicate(timeout=60)
    except Exception as exc:
        launcher.kill()
        raise AssertionError(f'{exc}\n{dump_logs(logs)}') from exc
    log = (logs / 'graph.log').read_text()
    assert 'Traceback' not in log + err, log + err
    assert launcher.returncode == 130, f'{err}\n{log}'
    assert yaml.safe_load(out)['exit'] == {'plant': 0}
    with AnyReader([bag]) as reader:  # metadata written: the recorder closed it
        read = sum(1 for _ in reader.messages())
    if not plant_up:  # the usual case: the plant imports for about a second after this
        assert read == 0 and 'closed' in log
