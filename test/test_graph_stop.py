"""The launcher stops its nodes in order: SIGINT, and a node still running after the grace
gets STACKS_SIGNAL (its threads' stacks into its log) before SIGKILL, with a line saying so."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from hydrobench.nodes.graph import stop_in_order

HANGS = """
import faulthandler, signal, sys, time
from hydrobench.nodes.forked import STACKS_SIGNAL
faulthandler.register(STACKS_SIGNAL, all_threads=True)
signal.signal(signal.SIGINT, signal.SIG_IGN)
def stuck_in_teardown():
    time.sleep(60)
print('up', flush=True)
stuck_in_teardown()
"""
STOPS = """
import time
print('up', flush=True)
try:
    time.sleep(60)
except KeyboardInterrupt:
    pass
"""


def _start(code: str, log: Path) -> subprocess.Popen[bytes]:
    out = log.open('wb')
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=out, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30
    while b'up' not in log.read_bytes():
        assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
        time.sleep(0.02)
    return proc


def test_a_node_that_ignores_sigint_leaves_its_stacks_and_is_killed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    hung = _start(HANGS, tmp_path / 'hung.log')
    fine = _start(STOPS, tmp_path / 'fine.log')
    killed = stop_in_order([('hung', hung), ('fine', fine)], grace=0.5)
    assert killed == ['hung']
    assert hung.returncode == -9 and fine.returncode == 0
    log = (tmp_path / 'hung.log').read_text()
    assert 'stuck_in_teardown' in log and 'most recent call first' in log
    assert 'hung did not stop within 0.5 s of SIGINT: killed' in capsys.readouterr().err
