"""A node process whose ROS teardown never returns still exits with its status
(nodes/exit_bound.py): a kernel timer runs ``_exit`` while the main thread is blocked in C
holding the interpreter lock, which no Python timeout could interrupt."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# libc's sleep called through PyDLL keeps the interpreter lock, as rcl's blocked
# destruction did: no other Python thread, and no signal handler, runs meanwhile
BLOCKED = '''
import ctypes
import sys
import time
from hydrobench.nodes.exit_bound import bounded
with bounded(int(sys.argv[1]), float(sys.argv[2])):
    if sys.argv[3] == 'hang':
        ctypes.PyDLL(None).sleep(60)
    time.sleep(0.05)
time.sleep(float(sys.argv[2]) + 0.5)  # past the bound: it must have been cancelled
sys.exit(3)
'''


def _timed(args: list[str],
           timeout: float = 30.0) -> tuple[subprocess.CompletedProcess[str], float]:
    start = time.monotonic()
    done = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=timeout)
    return done, time.monotonic() - start


def test_a_teardown_blocked_holding_the_interpreter_lock_exits_with_the_status() -> None:
    done, took = _timed([sys.executable, '-c', BLOCKED, '7', '1.0', 'hang'])
    assert done.returncode == 7, done.stderr
    assert took < 20.0  # not the 60 s sleep
    # the stacks came first, naming the blocked line
    assert 'Timeout' in done.stderr and 'line 8' in done.stderr, done.stderr


def test_a_teardown_that_ends_in_time_cancels_the_bound() -> None:
    done, _ = _timed([sys.executable, '-c', BLOCKED, '7', '1.0', 'quick'])
    assert done.returncode == 3, done.stderr
    assert 'Timeout' not in done.stderr


# the recorder's node destruction blocks in C as the hung ones did
RECORDER = '''
import ctypes
import sys
import rclpy.node
def hang(self):
    ctypes.PyDLL(None).sleep(60)
rclpy.node.Node.destroy_node = hang
from hydrobench.nodes import exit_bound
exit_bound.TEARDOWN_BOUND_S = 1.5
from hydrobench.nodes import recorder
sys.exit(recorder.main(sys.argv[1:]))
'''


@pytest.mark.ros
def test_a_recorder_hung_in_teardown_exits_0_with_its_bag_closed(ros_env: dict[str, str],
                                                                   tmp_path: Path) -> None:
    """Stopped by SIGINT, the recorder closes its bag and logs its exit; its teardown then
    never returns, and the process still ends with status 0, its bag readable."""
    bag = tmp_path / 'bag'
    node = subprocess.Popen(
        [sys.executable, '-c', RECORDER, '--ros-args', '-p', f'output:={bag}'],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert node.stdout is not None
        for line in node.stdout:
            if 'recording' in line:
                break
        os.kill(node.pid, signal.SIGINT)
        status = node.wait(timeout=30)  # not after the 60 s sleep
        log = node.stdout.read()
    finally:
        node.kill()
        node.wait()
    assert status == 0, log
    assert 'exit:' in log and 'Timeout' in log, log
    assert (bag / 'metadata.yaml').is_file()
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:  # nothing was published: closed and empty
        assert reader.message_count == 0


@pytest.mark.ros
def test_a_composed_graph_hung_in_teardown_exits_with_its_status(ros_env: dict[str, str],
                                                                  tmp_path: Path) -> None:
    """A composed graph whose configuration is bad (status 2), its rclpy shutdown blocked
    in C: the process ends with status 2 once the bound has passed."""
    script = '''
import ctypes
import sys
import rclpy
rclpy.try_shutdown = lambda *a, **k: ctypes.PyDLL(None).sleep(60)
from hydrobench.nodes import exit_bound
exit_bound.TEARDOWN_BOUND_S = 1.5
from hydrobench.nodes import composed
sys.exit(composed.main(sys.argv[1:]))
'''
    missing = tmp_path / 'missing.yaml'
    done, took = _timed([sys.executable, '-c', script, 'plant', '--ros-args', '-p',
                         f'scenario:={missing}'])
    assert done.returncode == 2, done.stdout + done.stderr
    assert 'missing.yaml' in done.stderr and 'Timeout' in done.stderr, done.stderr
    assert took < 20.0
