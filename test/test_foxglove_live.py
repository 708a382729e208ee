"""The live view: a real Foxglove protocol client sees what the bag of the same run holds."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from foxglove_client import SUBPROTOCOL, Received, collect
from test_graph_support import OPEN_LOOP, dump_logs, raw_messages, start_graph, write_scenario
from test_layouts import diagnostics_references

from hydrobench.config.scenario import load_scenario
from hydrobench.io import topics as T
from hydrobench.io.bag import TYPESTORE
from hydrobench.nodes.graph import node_command, node_env

pytestmark = pytest.mark.ros

TOPICS = ['/bench/pressure/a', '/bench/pressure/b', '/bench/valve/spool',
          '/bench/valve/command', '/bench/cylinder/joint_state']
"""Compared with the bag; subscribed after /diagnostics, the joint state last (it releases
tick 0)."""


def free_port() -> int:
    """A TCP port nobody listens on now (the OS's pick)."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def decoded(topic: str, raw: bytes, msgtypes: dict[str, str]) -> object:
    """The message as rosbags decodes CDR (an independent decoder of the bytes)."""
    return TYPESTORE.deserialize_cdr(raw, msgtypes[topic])


def values(topic: str, msg: object) -> tuple[float, ...]:
    """The numbers a view plots: pressure, Float64 data or position/velocity/effort."""
    if topic.startswith('/bench/pressure/'):
        return (msg.fluid_pressure, msg.header.stamp.sec, msg.header.stamp.nanosec)
    if topic.endswith('joint_state'):
        return (*msg.position, *msg.velocity, *msg.effort, msg.header.stamp.sec,
                msg.header.stamp.nanosec)
    return (msg.data,)


def test_client_sees_the_bag_of_the_same_lockstep_run(ros_env: dict[str, str],
                                                      tmp_path: Path) -> None:
    path = write_scenario(tmp_path, OPEN_LOOP, 1.0, 'open_loop_step')
    port = free_port()
    got: list[Received] = []
    client = threading.Thread(target=lambda: got.append(
        collect(f'ws://127.0.0.1:{port}', ['/diagnostics', *TOPICS], timeout=120.0,
                connect_timeout=90.0)))
    logs = tmp_path / 'logs'
    graph = start_graph(load_scenario(path), tmp_path / 'bag', 'lockstep', logs, overrides={
        'plant': {'foxglove_port': port, 'foxglove_wait': True, 'foxglove_rate': 125.0}})
    client.start()
    try:
        result = graph.wait(120.0)
    finally:
        graph.close()
    client.join(30.0)
    assert result.returncodes == {'recorder': 0, 'signal': 0, 'plant': 0}, dump_logs(logs)
    assert got, 'the client did not finish'
    seen = got[0]
    assert seen.subprotocol == SUBPROTOCOL
    # the bench's topics with their ROS 2 schemas
    for topic in TOPICS:
        chan = seen.channels[topic]
        assert chan['encoding'] == 'cdr' and chan['schemaEncoding'] == 'ros2msg'
    assert seen.channels['/bench/pressure/a']['schemaName'] == 'sensor_msgs/msg/FluidPressure'
    assert 'float64 fluid_pressure' in seen.channels['/bench/pressure/a']['schema']
    msgtypes = {t: c['schemaName'] for t, c in seen.channels.items()}

    bag: dict[tuple[str, int], tuple[float, ...]] = {}
    for topic, stamp, raw in raw_messages(tmp_path / 'bag'):
        if topic in TOPICS:
            bag[(topic, stamp)] = values(topic, decoded(topic, raw, msgtypes))
    # the plant waited for the client, so it sees the whole run at 125 Hz: every 8th tick
    # (all of it, 5 x 126 messages, 126 server times and the diagnostics, fits in the
    # server's backlog of 1024 per client: none is dropped even if the client stalls)
    grid = list(range(0, 1_000_000_001, 8_000_000))
    for topic in TOPICS:
        received = seen.messages.get(topic, [])
        assert [stamp for stamp, _ in received] == grid, topic
        for stamp, raw in received:
            assert values(topic, decoded(topic, raw, msgtypes)) == bag[(topic, stamp)], (
                topic, stamp)
    assert seen.times == grid  # lockstep: the server's time is the sim time

    # /diagnostics: what the shipped layouts select of it is there (PlotJuggler's are numbers)
    statuses = {}
    for _, raw in seen.messages['/diagnostics']:
        for status in TYPESTORE.deserialize_cdr(raw, T.DIAGNOSTIC_ARRAY).status:
            statuses[(status.hardware_id, status.name)] = {kv.key: kv.value
                                                           for kv in status.values}
    assert statuses[('hydrobench', 'hydrobench: plant')]['tick'] == '1000'  # the last one
    for hardware_id, name, key in diagnostics_references():
        assert (hardware_id, name) in statuses
        if key is not None:
            float(statuses[(hardware_id, name)][key])


def test_run_foxglove_serves_the_run(ros_env: dict[str, str], tmp_path: Path) -> None:
    """``hydrobench run --foxglove PORT --foxglove-wait``: the default 100 Hz, the whole run."""
    path = write_scenario(tmp_path, OPEN_LOOP, 0.5, 'open_loop_step')
    port = free_port()
    got: list[Received] = []
    client = threading.Thread(target=lambda: got.append(collect(
        f'ws://127.0.0.1:{port}', ['/bench/cylinder/joint_state'], timeout=120.0,
        connect_timeout=90.0)))
    client.start()
    proc = subprocess.run(
        [sys.executable, '-m', 'hydrobench.cli.main', 'run', str(path), '-o',
         str(tmp_path / 'bag'), '--foxglove', str(port), '--foxglove-host', '127.0.0.1',
         '--foxglove-wait'], capture_output=True, text=True, env=node_env(), timeout=180)
    client.join(30.0)
    assert proc.returncode == 0, proc.stderr
    assert f'live view: open ws://127.0.0.1:{port} in Foxglove' in proc.stderr
    stamps = [stamp for stamp, _ in got[0].messages['/bench/cylinder/joint_state']]
    assert stamps == list(range(0, 500_000_001, 10_000_000))


def test_bad_foxglove_parameters_are_one_line(ros_env: dict[str, str]) -> None:
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        for params, text in (([f'foxglove_port:={port}'], 'cannot serve on 127.0.0.1'),
                             (['foxglove_port:=70000'], 'no TCP port'),
                             (['foxglove_wait:=true'], 'needs foxglove_port')):
            args = ['-p', f'bench:={Path(__file__).parents[1] / "config" / "bench.yaml"}']
            for p in params:
                args += ['-p', p]
            proc = subprocess.run(node_command('plant', ros_args=args), capture_output=True,
                                  text=True, env=node_env(), timeout=60)
            assert proc.returncode == 2, proc.stderr
            assert proc.stderr.startswith('plant: error: parameter foxglove_'), proc.stderr
            assert text in proc.stderr and 'Traceback' not in proc.stderr


def test_run_has_the_foxglove_options() -> None:
    proc = subprocess.run([sys.executable, '-m', 'hydrobench.cli.main', 'run', '--help'],
                          capture_output=True, text=True, env=node_env(), timeout=60)
    assert '--foxglove [PORT]' in proc.stdout and '--foxglove-host' in proc.stdout
