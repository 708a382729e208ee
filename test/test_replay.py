"""``hydrobench replay``: timing, payloads, topic selection, remapping, /clock and errors.

The replayer runs as a subprocess (``python -m hydrobench.nodes.replay``); a listener node in the
test process records what arrives and when.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import pytest

from hydrobench.model.errors import HydrobenchError

REPO = Path(__file__).resolve().parents[1]
COMMAND = '/bench/valve/command'
PRESSURE = '/bench/pressure/a'
T0_NS = 5_000_000_000
"""Log time of the first message: the bags do not start at zero, like real recordings."""
NS = 1_000_000_000


def make_bag(path: Path, seconds: float, hz: int) -> dict[str, list[tuple[int, bytes]]]:
    """Two topics at ``hz`` for ``seconds`` (both ends included); (t_ns, CDR) per topic."""
    from hydrobench.io import BagWriter

    n = round(seconds * hz) + 1
    step = NS // hz
    with BagWriter(path, chunk_size=64 * 1024) as writer:
        for k in range(n):
            t = T0_NS + k * step
            writer.write_float64(COMMAND, t, 0.001 * k)
            writer.write_fluid_pressure(PRESSURE, t, 1e5 + k)
    from rosbags.highlevel import AnyReader

    expected: dict[str, list[tuple[int, bytes]]] = {COMMAND: [], PRESSURE: []}
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            expected[conn.topic].append((t, bytes(raw)))
    assert all(len(v) == n for v in expected.values())
    return expected


@pytest.fixture(scope='module')
def bag10(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A 10 s bag, two topics at 100 Hz."""
    path = tmp_path_factory.mktemp('replay') / 'bag10'
    return path, make_bag(path, 10.0, 100)


class Listener:
    """A node in the test process recording (arrival perf_counter_ns, CDR) per topic.

    PRESSURE is subscribed as FluidPressure, every other topic as Float64.
    """

    def __init__(self, topics: Sequence[str], sim_time: bool = False) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import FluidPressure
        from std_msgs.msg import Float64

        from hydrobench.nodes.common import bench_qos

        self.context = rclpy.Context()
        rclpy.init(args=[], context=self.context)
        overrides = [Parameter('use_sim_time', value=True)] if sim_time else []
        self.node = rclpy.create_node('replay_listener', context=self.context,
                                      parameter_overrides=overrides)
        self.received: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
        self.sim_ns: list[int] = []
        self.lock = threading.Lock()
        for topic in topics:
            msgtype = FluidPressure if topic == PRESSURE else Float64
            self.node.create_subscription(
                msgtype, topic, self._callback(topic), bench_qos(1000), raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _callback(self, topic: str):  # noqa: ANN202
        def on_message(raw: bytes) -> None:
            now = time.perf_counter_ns()
            with self.lock:
                self.received[topic].append((now, bytes(raw)))
                self.sim_ns.append(self.node.get_clock().now().nanoseconds)

        return on_message

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except ExternalShutdownException:
            pass

    def payloads(self, topic: str) -> list[bytes]:
        """CDR of the messages received on ``topic``, in arrival order."""
        with self.lock:
            return [raw for _, raw in self.received[topic]]

    def span_s(self, topic: str) -> float:
        """Seconds from the first to the last arrival on ``topic``."""
        with self.lock:
            times = [t for t, _ in self.received[topic]]
        return (times[-1] - times[0]) / NS

    def close(self) -> None:
        """Stop spinning and shut this node's context down."""
        self.context.try_shutdown()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


@contextmanager
def listening(topics: Sequence[str], sim_time: bool = False) -> Iterator[Listener]:
    """A running ``Listener``, closed at the end."""
    listener = Listener(topics, sim_time)
    try:
        yield listener
    finally:
        listener.close()


def replay_cmd(*args: str) -> list[str]:
    """Command line of the replayer subprocess."""
    return [sys.executable, '-m', 'hydrobench.nodes.replay', *args]


def env() -> dict[str, str]:
    """The test environment (ros_env's DDS settings) with the repository importable."""
    return {**os.environ, 'PYTHONPATH': str(REPO)}


def run_replay(*args: str, timeout: float = 30) -> subprocess.CompletedProcess[str]:
    """Run the replayer to its end."""
    return subprocess.run(replay_cmd(*args), env=env(), capture_output=True, text=True,
                          timeout=timeout, check=False)


def wait_for(listener: Listener, topic: str, count: int, timeout: float) -> None:
    """Wait until ``count`` messages arrived on ``topic`` (the replay flushes before exit)."""
    deadline = time.monotonic() + timeout
    while len(listener.payloads(topic)) < count and time.monotonic() < deadline:
        time.sleep(0.01)


@pytest.mark.ros
def test_replay_keeps_timing_order_and_payloads(ros_env: dict, bag10: tuple[Path, dict]) -> None:
    """10 s of bag take 10 s (within 2 %); every message arrives once, in order, unchanged."""
    path, expected = bag10
    with listening([COMMAND, PRESSURE]) as listener:
        result = run_replay(str(path), '--wait-subscribers', '1')
        assert result.returncode == 0, result.stderr
        for topic in (COMMAND, PRESSURE):
            wait_for(listener, topic, len(expected[topic]), 2.0)
            assert listener.payloads(topic) == [raw for _, raw in expected[topic]], topic
            span = listener.span_s(topic)
            assert span == pytest.approx(10.0, rel=0.02), (topic, span)
    assert 'replayed 2002 messages' in result.stderr


@pytest.mark.ros
def test_rate_topics_remap_and_clock(ros_env: dict, bag10: tuple[Path, dict]) -> None:
    """--rate 2 halves the time; --topics and --remap select and rename; --clock drives a
    use_sim_time node's clock along the bag's time."""
    path, expected = bag10
    renamed = '/replayed/command'
    last_ns = expected[COMMAND][-1][0]
    with listening([renamed, COMMAND, PRESSURE], sim_time=True) as listener:
        result = run_replay(str(path), '--rate', '2', '--topics', COMMAND,
                            '--remap', f'{COMMAND}:={renamed}', '--clock', '100',
                            '--wait-subscribers', '1')
        assert result.returncode == 0, result.stderr
        wait_for(listener, renamed, len(expected[COMMAND]), 2.0)
        time.sleep(0.2)
        assert listener.payloads(renamed) == [raw for _, raw in expected[COMMAND]]
        assert listener.payloads(COMMAND) == []
        assert listener.payloads(PRESSURE) == []
        span = listener.span_s(renamed)
        assert span == pytest.approx(5.0, rel=0.02), span
        now_ns = listener.node.get_clock().now().nanoseconds
        with listener.lock:
            sim = list(listener.sim_ns)
    assert abs(now_ns - last_ns) < 20_000_000, (now_ns, last_ns)
    # While playing, the sim clock at each arrival trails the message's bag time by at most
    # one clock period (10 ms wall = 20 ms bag at rate 2) plus delivery jitter.
    lags = sorted(t - s for (t, _), s in zip(expected[COMMAND], sim, strict=True)
                  if s > 0)
    assert len(lags) > 0.9 * len(sim)
    assert -5_000_000 < lags[len(lags) // 2] < 30_000_000, lags[len(lags) // 2]


@pytest.mark.ros
def test_start_offset_loop_and_ctrl_c(ros_env: dict, tmp_path: Path) -> None:
    """--start-offset 1 skips the first second; --loop repeats; SIGINT ends with exit 130."""
    path = tmp_path / 'bag2'
    expected = make_bag(path, 2.0, 100)[COMMAND]
    tail = [raw for t, raw in expected if t >= T0_NS + NS]
    with listening([COMMAND]) as listener:
        proc = subprocess.Popen(
            replay_cmd(str(path), '--start-offset', '1', '--loop', '--topics', COMMAND,
                       '--rate', '2', '--wait-subscribers', '1'),
            env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for(listener, COMMAND, 2 * len(tail) + 20, 15.0)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        got = listener.payloads(COMMAND)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ['hydrobench: interrupted']
    assert got[: 2 * len(tail)] == tail + tail
    assert got[2 * len(tail):] == tail[: len(got) - 2 * len(tail)]


def _corrupt(tmp: Path) -> Path:
    path = tmp / 'corrupt'
    make_bag(path, 0.5, 100)
    mcap = next(path.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    data[100:-100] = bytes(len(data) - 200)
    mcap.write_bytes(bytes(data))
    return path


def _small(tmp: Path) -> Path:
    make_bag(tmp / 'ok', 0.1, 100)
    return tmp / 'ok'


def _not_a_bag(tmp: Path) -> Path:
    path = tmp / 'junk'
    path.mkdir()
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [')
    return path


@pytest.mark.parametrize(('make', 'extra', 'message'), [
    (lambda tmp: tmp / 'missing', [], 'does not exist'),
    (_corrupt, [], 'bag'),
    (_not_a_bag, [], 'cannot open bag'),
    (_small, ['--topics', '/nope'],
     'not in bag'),
    (_small, ['--remap', '/x:=/y'],
     'not a replayed topic'),
    (_small, ['--rate', '-1'], '--rate'),
])
def test_bad_input_is_one_line(ros_env: dict, tmp_path: Path, make, extra: list[str],  # noqa: ANN001
                               message: str) -> None:
    """A missing or corrupt bag or a bad option: one error line, exit 2, no traceback."""
    result = run_replay(str(make(tmp_path)), *extra, timeout=20)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith('hydrobench: error: ') and message in lines[0], lines[0]


def test_cli_registration_calls_the_same_command(tmp_path: Path) -> None:
    """``cli_replay.register`` adds ``replay``, which runs hydrobench.nodes.replay.cmd_replay."""
    from hydrobench.cli import replay as cli_replay
    from hydrobench.nodes import replay

    parser = argparse.ArgumentParser(prog='hydrobench')
    cli_replay.register(parser.add_subparsers(dest='command'))
    args = parser.parse_args(['replay', str(tmp_path / 'missing'), '--clock', '--loop',
                              '--remap', 'a:=b', 'c:=/d'])
    assert args.func is replay.cmd_replay
    assert args.clock == replay.DEFAULT_CLOCK_HZ and args.loop
    assert replay.parse_remaps(args.remap) == {'/a': '/b', '/c': '/d'}
    with pytest.raises(HydrobenchError, match='does not exist'):
        args.func(args)


def test_main_cli_error_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture,
                             tmp_path: Path) -> None:
    """Through ``hydrobench.cli.main.main`` a missing bag is one line and exit 2."""
    from hydrobench.cli import main as cli

    assert cli.main(['replay', str(tmp_path / 'missing'), '--rate', '2']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'hydrobench: error: bag {tmp_path / "missing"} does not exist']
