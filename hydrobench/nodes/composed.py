"""The graph's nodes in one process (``hydrobench run --composed``): one executor, one import.

``python -m hydrobench.nodes.composed recorder,controller,signal,plant --ros-args
--params-file FILE`` builds the named nodes (each reads its own section of the params file,
as in its own process) and spins them on one events executor. Between nodes of one process
DDS delivers without waking another process, and the imports, the scenario load and the
DDS discovery happen once: a lockstep tick costs the work of the nodes, not a round trip
between processes. The topics, the handshake and the bag are those of the separate
processes (docs/interface.md); other nodes, a foreign controller too, still connect.

The run ends when the plant ends; a node that ends itself before (the recorder after the
final tick in lockstep) is finished and removed at once. Then the others are finished in
the graph's stop order (signal, controller: flush; recorder: drain and close the bag).
SIGINT/SIGTERM stop the plant first, the same way. Exit status: the plant's, or the first
other node's that failed; configuration errors print one line and give EXIT_CONFIG.

``python -m hydrobench.nodes.composed --serve`` is a persistent worker (nodes/workers.py):
it imports the nodes (rclpy, the kernels, scipy) once, then runs one composed graph per
request line on stdin, each with its own rclpy context, environment and log file.
"""

from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time
from collections.abc import Sequence

import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from hydrobench.model.errors import HydrobenchError
from hydrobench.nodes import common as C
from hydrobench.nodes import exit_bound
from hydrobench.nodes.dds_profile import frequent_heartbeats

STOP_ORDER = ('plant', 'signal', 'controller', 'recorder')
PRELOAD = (*(f'hydrobench.nodes.{n}' for n in STOP_ORDER), 'hydrobench.simulation.offline',
           'hydrobench.simulation.faults', 'hydrobench.config.scenario', 'hydrobench.io')
"""What a graph worker imports before its first graph (the nodes import these lazily)."""
_after = {'SIGINT': signal.SIG_DFL}
"""SIGINT's handler once a graph has ended (a worker between graphs ignores it)."""
RECORDER_WAIT_S = 5.0
"""After the plant: how long the recorder may take to end by itself before it is stopped."""


def _make(name: str) -> C.BenchNode:
    if name == 'plant':
        from hydrobench.nodes.plant import PlantNode

        return PlantNode()
    if name == 'signal':
        from hydrobench.nodes.signal import SignalNode

        return SignalNode()
    if name == 'controller':
        from hydrobench.nodes.controller import ControllerNode

        return ControllerNode()
    if name == 'recorder':
        from hydrobench.nodes.recorder import RecorderNode

        return RecorderNode()
    raise C.NodeConfigError(f'no node {name!r} (nodes: {", ".join(STOP_ORDER)})')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: the named nodes (comma-separated, start order) in this process, whose
    writers heartbeat every 20 ms as a node process's do (nodes/dds_profile.py)."""
    with frequent_heartbeats():
        return _run_nodes(argv)


def _run_nodes(argv: Sequence[str] | None) -> int:
    full = list(sys.argv if argv is None else ['composed', *argv])
    own = remove_ros_args(full)[1:]
    if len(own) != 1:
        print('composed: error: give the nodes to run, comma-separated', file=sys.stderr)
        return C.EXIT_CONFIG
    names = [n for n in own[0].split(',') if n]
    if 'plant' not in names:
        print('composed: error: the plant must be one of the nodes', file=sys.stderr)
        return C.EXIT_CONFIG
    from hydrobench.config.errors import ConfigError

    try:
        rclpy.init(args=full, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl reports bad --ros-args as a bare RCLError
        print(f'composed: error: bad ROS arguments: {exc}', file=sys.stderr)
        return C.EXIT_CONFIG
    nodes: dict[str, C.BenchNode] = {}
    finished: list[str] = []
    status = 1  # an exception out of a node
    try:
        try:
            for name in names:
                # a recorder stopped while it opens its bag still closes it (as on its own)
                with C.deferred_signals(name == 'recorder') as caught:
                    nodes[name] = _make(name)
                if caught:
                    raise KeyboardInterrupt
        except (ConfigError, HydrobenchError, ValueError) as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            status = C.EXIT_CONFIG
            return status
        except KeyboardInterrupt:  # SIGINT while a node is built: end those already built
            _finish_built(nodes)
            status = 0
            return status
        status = _spin(nodes, finished)
        return status
    finally:
        C.release_signals(_after['SIGINT'])
        # bounded as a node process's teardown is (exit_bound.py); in a worker, its exit
        # ends this graph with its status, and the next graph gets a new worker
        with exit_bound.bounded(status):
            for name, node in nodes.items():
                if name != 'recorder' or name not in finished:
                    node.destroy_node()
            rclpy.try_shutdown()


def _finish_built(nodes: dict[str, C.BenchNode]) -> None:
    """Interrupted before the plant was built: finish the nodes there are, in the stop
    order (a recorder closes its bag, empty but complete)."""
    if not nodes:
        return
    executor = C.spinning(list(nodes.values()), next(iter(nodes.values())))
    for name in STOP_ORDER:
        if name in nodes:
            node = nodes[name]
            node.request_stop(0, 'SIGINT')
            node.finish(executor)
            executor.remove_node(node)


def _spin(nodes: dict[str, C.BenchNode], finished: list[str]) -> int:
    """Spin every node until the plant ends; finish them in the stop order; exit status."""
    plant = nodes['plant']
    executor = C.spinning(list(nodes.values()), plant)

    def finish(name: str) -> None:
        node = nodes[name]
        node.request_stop(0, node.stop_reason or 'the graph ends')
        node.finish(executor)
        node.get_logger().info(f'exit: {time.process_time():.2f} s CPU in this process')
        executor.remove_node(node)
        if name == 'recorder':  # gone from the graph: a plant lingering for it goes on
            node.destroy_node()
        # the others stay until the end: the events executor may still hold events of a
        # node it no longer spins, and one run on a destroyed node raised (InvalidHandle)
        # out of the recorder's drain, which then left its bag unclosed
        finished.append(name)

    while not plant.done.done():
        executor.spin_until_future_complete(plant.done, timeout_sec=0.05)
        for name, node in nodes.items():
            if name != 'plant' and name not in finished and node.done.done():
                finish(name)  # e.g. the recorder has the final tick: the plant stops lingering
    finish('plant')
    recorder = nodes.get('recorder')
    if recorder is not None and 'recorder' not in finished and plant.stop_reason == 'done':
        # the scenario ran to its end: the final tick is on its way (a stop by a signal
        # has no final tick to wait for; the recorder drains what came and closes)
        recorder.get_logger().info('waiting for the final tick')
        executor.spin_until_future_complete(recorder.done, timeout_sec=RECORDER_WAIT_S)
    for name in STOP_ORDER:
        if name in nodes and name not in finished:
            finish(name)
    codes = [plant.exit_code, *(nodes[n].exit_code for n in finished if n != 'plant')]
    return next((c for c in codes if c), 0)


def serve() -> int:
    """Worker loop: each stdin line ``{"argv": [...], "env": {...}, "log": path}`` runs
    ``main(argv)`` with that environment, its output into ``log``; the answer is one line
    ``{"code": status}`` on stdout. Ends at the end of stdin."""
    # outside a graph a SIGINT (a stop that came before or after it ran) is ignored
    _after['SIGINT'] = signal.SIG_IGN
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in PRELOAD:  # the imports (rclpy, kernels, scipy) before the first graph
        __import__(name)
    answers = os.fdopen(os.dup(1), 'w')
    saved = os.dup(1), os.dup(2)
    while True:
        line = sys.stdin.readline()
        if not line:
            sys.stdout.flush()
            os._exit(0)  # nothing left to finish: skip the interpreter's slow teardown
        request = json.loads(line)
        os.environ.clear()
        os.environ.update(request['env'])
        with open(request['log'], 'ab') as log:
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
        try:
            signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a new process
            code = main(request['argv'])
        except KeyboardInterrupt:  # before main had its own handling
            code = 0
        except Exception as exc:  # noqa: BLE001 - the worker outlives a failed graph
            print(f'composed: error: {type(exc).__name__}: {exc}', file=sys.stderr)
            code = 1
        finally:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            gc.unfreeze()  # the graph's objects may go now (spinning froze them)
        answers.write(json.dumps({'code': code}) + '\n')
        answers.flush()


if __name__ == '__main__':
    sys.exit(serve() if sys.argv[1:] == ['--serve'] else main())
