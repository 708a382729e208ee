"""A node's main loop stops at SIGINT or SIGTERM while its executor waits (common.spinning):
the signal is relayed at once, not handled when the executor next returns."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]

# the executor would return (and Python run the handler) only after a minute
# a recorder flushes on a timer, whose callback would run the handler: not for 100 s
RECORDER = '''
import sys
import time
from hydrobench.nodes import common as C
C.SPIN_TIMEOUT_S = 60.0
from hydrobench.nodes import recorder
sys.exit(recorder.main(sys.argv[1:]))
'''


def _recorder(bag: Path, parameter: str) -> subprocess.Popen[str]:
    """The RECORDER process recording into ``bag`` with one more ``parameter``
    (name:=value); its output on its stdout."""
    return subprocess.Popen(
        [sys.executable, '-c', RECORDER, '--ros-args', '-p', f'output:={bag}',
         '-p', parameter],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_waiting_node_at_once(ros_env: dict[str, str], tmp_path: Path,
                                                signum: int) -> None:
    """A recorder with nothing to record, its executor waiting up to 60 s, ends within a
    few seconds of the signal with its bag closed and status 0."""
    bag = tmp_path / 'bag'
    node = _recorder(bag, 'flush_period:=100.0')
    try:
        assert node.stdout is not None
        for line in node.stdout:
            if 'recording' in line:
                break
        time.sleep(1.0)  # from its build into its main loop
        os.kill(node.pid, signum)
        assert node.wait(timeout=30) == 0, node.stdout.read()  # not after the 60 s wait
    finally:
        node.kill()
        node.wait()
    assert (bag / 'metadata.yaml').is_file()


# a node whose build fails (status 2), then a SIGINT once run() has returned, as the
# launcher sends one to every node when a peer died
AFTER_RUN = '''
import os
import signal
import sys
import time
from hydrobench.nodes import common as C
def make(own):
    raise ValueError('no such scenario')
code = C.run('plant', make, [])
print(signal.getsignal(signal.SIGINT) is signal.SIG_IGN,
      signal.getsignal(signal.SIGTERM) is signal.SIG_IGN, flush=True)
os.kill(os.getpid(), signal.SIGINT)
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(0.2)
sys.exit(code)
'''


def test_a_stop_after_the_node_ended_leaves_its_status(ros_env: dict[str, str]) -> None:
    """Once ``run`` has returned, SIGINT and SIGTERM are ignored: the node's own status
    stands (a finished plant once ended with 130, Python's KeyboardInterrupt, when the
    launcher stopped the others after a peer's death)."""
    done = subprocess.run([sys.executable, '-c', AFTER_RUN], cwd=REPO, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert done.stdout.split() == ['True', 'True'], done.stdout + done.stderr
    assert 'no such scenario' in done.stderr


# a probe in its own process: the recorder's progress publisher (the bag's announcement,
# which the plant's tick 0 waits for) must not exist before a command publisher does
PROBE = '''
import sys
import time
import rclpy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node('probe')
def progress():
    return node.count_publishers('/bench/recorder/progress')
deadline = time.monotonic() + 30.0
while not node.count_subscribers('/bench/valve/command') and time.monotonic() < deadline:
    time.sleep(0.01)  # the recorder is up: its command subscription is seen
time.sleep(1.0)
before = progress()
pub = node.create_publisher(Float64, '/bench/valve/command', 10)
deadline = time.monotonic() + 30.0
while not progress() and time.monotonic() < deadline:
    time.sleep(0.01)
print(before, progress(), flush=True)
'''


def test_a_real_time_recorder_announces_its_bag_once_commands_can_come(
        ros_env: dict[str, str], tmp_path: Path) -> None:
    """With ``expect_command_publishers`` 1 (``hydrobench run`` in real time) the recorder
    creates its progress publisher only once its command subscription has matched one: a
    command taken before that match would wait for a foreign writer's 3 s heartbeat."""
    bag = tmp_path / 'bag'
    node = _recorder(bag, 'expect_command_publishers:=1')
    try:
        probe = subprocess.run([sys.executable, '-c', PROBE], cwd=REPO, capture_output=True,
                               text=True, timeout=90)
        assert probe.stdout.split() == ['0', '1'], probe.stdout + probe.stderr
    finally:
        node.send_signal(signal.SIGINT)
        try:
            node.wait(timeout=30)
        finally:
            node.kill()
    assert (bag / 'metadata.yaml').is_file()
