"""Start, watch and stop the bench's node graph: what ``hydrobench run`` does.

Plant, signal, controller (when the scenario closes a loop) and recorder each run as their
own process (``python -m hydrobench.nodes.<name>``), with parameters in one YAML params
file. The start-up handshake needs no sleeps: every node that publishes waits until its
publisher has the expected matched subscriptions before it subscribes to its trigger, and
the plant waits for all of them (see docs/interface.md), so no first message is lost.

The run ends when the plant has done the scenario's last tick: the signal and controller
are stopped with SIGINT (they flush their publishers), the recorder ends by itself after the
final tick in lockstep, or is stopped with SIGINT in real time (it drains its queues and
closes the bag). No ROS import here: this module is plain process management.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from hydrobench.control.pid import PIDGains
from hydrobench.io.bag_dir import prepare_bag_dir
from hydrobench.model.errors import HydrobenchError
from hydrobench.nodes import dds_shm, stimulus_param
from hydrobench.nodes.bulk import bulk_topics
from hydrobench.nodes.forked import STACKS_SIGNAL, can_fork, fork_node

if TYPE_CHECKING:
    from hydrobench.nodes.workers import GraphWorker

LOCKSTEP = 'lockstep'
REALTIME = 'realtime'
NODE_ORDER = ('plant', 'controller', 'signal', 'recorder')
"""Start order: the plant first, whose build (its model) takes longest; the handshake
needs no order. The recorder subscribes first and opens its bag (rosbags' imports, in its
own process) while DDS discovers it. Measured start -> tick 0 of position_servo with a
bytecode cache, 8 interleaved runs each: median 0.62 s, against 0.81 s with the recorder's
imports done in the launcher before its fork, 50 ms of settling and 20 ms checks."""
COMPOSED_ORDER = ('recorder', 'controller', 'signal', 'plant')
"""Build order in one process (--composed): listeners first, the plant last."""
STOP_ORDER = ('plant', 'signal', 'controller', 'recorder')
_STOPS = {signal.SIGINT, signal.SIGTERM}


class GraphError(HydrobenchError):
    """A node of the graph failed or the graph could not be started."""


def node_env(base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of the node processes: hydrobench importable, DDS on localhost unless set."""
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    root = str(Path(__file__).resolve().parents[2])
    paths = [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    if root not in paths:
        env['PYTHONPATH'] = os.pathsep.join([root, *paths])
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def node_command(name: str, params_file: str | os.PathLike[str] | None = None,
                 ros_args: list[str] | None = None) -> list[str]:
    """The command line running node ``name`` with this Python."""
    cmd = [sys.executable, '-m', f'hydrobench.nodes.{name}', '--ros-args',
           '-r', f'__node:={name}']
    if params_file is not None:
        cmd += ['--params-file', str(params_file)]
    return cmd + list(ros_args or [])


def plan(scenario: Any, output: str | os.PathLike[str], mode: str = LOCKSTEP, *,
         external_controller: bool = False, record: bool = True,
         overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, dict[str, Any]]:
    """Parameters of each node of the graph for ``scenario`` (a loaded Scenario).

    ``overrides`` maps a node name to parameters replacing the planned ones.
    """
    if mode not in (LOCKSTEP, REALTIME):
        raise GraphError(f'clock mode must be {LOCKSTEP!r} or {REALTIME!r}, got {mode!r}')
    closed = scenario.closed_loop
    own_controller = closed and not external_controller
    scenario_file = str(Path(scenario.file).resolve())
    recorder = 1 if record else 0
    common: dict[str, Any] = {'scenario': scenario_file, 'clock_mode': mode}
    lockstep = mode == LOCKSTEP
    # the joint state feeds the controller and, in real time, the signal (it takes tick 0's
    # time from it); the recorder takes it and the other sensor topics (lockstep: setpoint
    # and command too) from the plant's bulk feed, and the lockstep signal follows the ticks
    # there: a lockstep tick is then a publish to each reader that needs it at once
    joint_readers = (1 if closed else 0) + (0 if lockstep else 1)
    nodes: dict[str, dict[str, Any]] = {
        'plant': {
            **common,
            'expect_subscribers': joint_readers,
            # the recorder and (lockstep: it follows the ticks there) the signal
            'expect_bulk_subscribers': recorder + (1 if lockstep else 0),
            'expect_command_publishers': 1,
            # tick 0 once the recorder's bag is open (it then publishes its progress)
            'expect_recorder': recorder,
            # lockstep closed loop: the plant publishes the setpoints the signal sends ahead,
            # each before its tick's state
            'publish_setpoint': lockstep and closed,
            'expect_setpoint_subscribers': 1 if lockstep and closed else 0,
            # after the last tick, stay until the recorder has it all (it then unsubscribes)
            'linger': 30.0 if record else 0.0,
            # lockstep flow control: never more than this many ticks ahead of the recorder,
            # below the depth of the publishers it reads (the plant's 1000; 100 for a foreign
            # controller's, docs/interface.md) so that a recorder starved of CPU loses no
            # message; a shorter window throttles the plant (300 ran open_loop_step at 0.25x)
            'recorder_window': (90 if external_controller else 900) if record and lockstep
            else 0,
        },
        # its output's readers: the plant alone (lockstep closed loop: the setpoints sent
        # ahead), else the plant or controller and the recorder
        'signal': {**common, 'expect_subscribers': 1 if lockstep else 1 + recorder,
                   'follow_bulk': lockstep},
    }
    # the other nodes get what they need of the scenario as parameters: only the plant
    # loads it (a load imports the model; it took each node process about a second)
    stimulus = stimulus_param.to_json(scenario.stimulus)
    if stimulus:
        nodes['signal'] = {'clock_mode': mode, 'stimulus': stimulus, 'rate': scenario.rate,
                           'duration': scenario.duration, 'actuator': scenario.actuator,
                           'output': 'setpoint' if closed else 'command',
                           'expect_subscribers': 1 if lockstep else 1 + recorder,
                           'follow_bulk': lockstep}
    if own_controller:
        gains = scenario.controller or PIDGains()
        nodes['controller'] = {
            'clock_mode': mode, 'expect_subscribers': 1 if lockstep else 1 + recorder,
            'rate': scenario.rate,
            'actuator': scenario.actuator,
            'measurement': 'velocity' if scenario.circuit == 'motor_velocity_servo'
            else 'position',
            **{f.name: getattr(gains, f.name) for f in dataclasses.fields(gains)}}
    if record:
        nodes['recorder'] = {
            'clock_mode': mode, 'output': str(Path(output).resolve()), 'bulk': True,
            'actuator': scenario.actuator, 'rate': scenario.rate,
            'decimation': max(1, round(scenario.rate / scenario.output_rate)),
            'final_tick': round(scenario.duration * scenario.rate),
            'scenario_name': scenario.name,
            # real time: the commands come straight from their publisher (a foreign
            # controller's too), lockstep through the plant's bulk feed
            'expect_command_publishers': 0 if lockstep else 1}
    for name, params in (overrides or {}).items():
        if name not in nodes:
            raise GraphError(f'no node {name!r} in this graph (nodes: {", ".join(nodes)})')
        nodes[name].update(params)
    if 'recorder' in nodes:
        # the recorder's own clock stamps only topics that are not the plant's tick topics
        # (which carry or pair with the plant's stamps): sim time for those in lockstep
        own = set(bulk_topics(scenario.actuator))
        topics = nodes['recorder'].get('topics', own)
        nodes['recorder'].setdefault(
            'use_sim_time', lockstep and any(t.partition('=')[0].strip() not in own
                                             for t in topics))
    return nodes


def write_params(nodes: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """Write a ROS 2 params file for ``nodes`` (block YAML, JSON-quoted scalars)."""
    lines = []
    for name, params in nodes.items():
        lines += [f'{name}:', '  ros__parameters:']
        lines += [f'    {key}: {json.dumps(value)}' for key, value in params.items()]
    path.write_text('\n'.join(lines) + '\n')
    return path


@dataclass
class GraphResult:
    """Exit codes of the nodes and how long the run took (s)."""

    returncodes: dict[str, int | None]
    wall_time: float
    interrupted: bool = False
    logs: dict[str, Path] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    """What happened to the bag beyond a normal close, a line each (a rebuild after the
    recorder was killed, with what was lost; no bag at all)."""
    housekeeping: list[str] = field(default_factory=list)
    """What the launcher did before it started the nodes, a line each (the shared-memory
    files of dead DDS processes it removed: nodes/dds_shm.py)."""


class Graph:
    """The node processes of one run; ``start``, then ``wait`` (or ``stop``)."""

    def __init__(self, scenario: Any, output: str | os.PathLike[str], mode: str = LOCKSTEP, *,
                 external_controller: bool = False, record: bool = True,
                 overwrite: bool = False, log_dir: str | os.PathLike[str] | None = None,
                 env: Mapping[str, str] | None = None,
                 overrides: Mapping[str, Mapping[str, Any]] | None = None,
                 composed: bool = False, worker: GraphWorker | None = None,
                 fork: bool = False) -> None:
        self.scenario = scenario
        self.fork = fork
        """Fork the node processes from this one (nodes/forked.py) where it can: only a
        launcher process that ran no rclpy itself may (``run_graph`` does)."""
        self.composed = composed or worker is not None
        """Every node in one process (nodes/composed.py), known here as 'plant'."""
        self.worker = worker
        """Composed: the persistent process running the graph (default: a new process)."""
        if self.composed and mode != LOCKSTEP:
            raise GraphError('composed runs lockstep only: in one process the other nodes '
                             "would share the real-time plant's interpreter lock")
        self.output = Path(output)
        self.mode = mode
        self.overwrite = overwrite
        self.nodes = plan(scenario, output, mode, external_controller=external_controller,
                          record=record, overrides=overrides)
        self.env = node_env(env)
        self.log_dir = Path(log_dir) if log_dir is not None else None
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.may_fail: set[str] = set()
        """Nodes whose failure does not end the run (e.g. one a test kills on purpose)."""
        self.logs: dict[str, Path] = {}
        self._files: list[IO[bytes]] = []
        self._tmp = tempfile.TemporaryDirectory(prefix='hydrobench-graph-')
        self.params_file = write_params(self.nodes, Path(self._tmp.name) / 'params.yaml')
        self.started_at = 0.0
        self._notes: list[str] | None = None
        self._housekeeping: list[str] = []

    def start(self) -> None:
        """Prepare the output and start every node process."""
        if 'recorder' in self.nodes:
            prepare_bag_dir(self.output, self.overwrite)
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        cleaned = dds_shm.clean_before_start(self.env)
        if cleaned:
            self._housekeeping.append(cleaned)
        self.started_at = time.monotonic()
        # a Ctrl-C (SIGTERM) while the nodes start acts once each started one is in
        # ``procs``, so that ``stop`` stops it: none is left running on its own (a graph
        # worker's process, which may be started here, must not inherit the block)
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOPS if self.worker is None else ())
        try:
            if self.composed:
                self._start_composed()
                return
            for name in NODE_ORDER:
                if name not in self.nodes:
                    continue
                out: IO[bytes] | None = None
                if self.log_dir is not None:
                    self.logs[name] = self.log_dir / f'{name}.log'
                    out = self.logs[name].open('wb')
                    self._files.append(out)
                self.procs[name] = self._spawn(node_command(name, self.params_file), out)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)

    def _start_composed(self) -> None:
        names = ','.join(n for n in COMPOSED_ORDER if n in self.nodes)
        args = [names, '--ros-args', '--params-file', str(self.params_file)]
        out: IO[bytes] | None = None
        if self.log_dir is not None:
            log = self.log_dir / 'graph.log'
            self.logs = {name: log for name in self.nodes}
            if self.worker is not None:
                log.write_bytes(b'')
                self.procs['plant'] = self.worker.run(args, self.env, log)  # type: ignore[assignment]
                return
            out = log.open('wb')
            self._files.append(out)
        elif self.worker is not None:
            raise GraphError('a graph worker needs a log directory')
        self.procs['plant'] = self._spawn(
            [sys.executable, '-m', 'hydrobench.nodes.composed', *args], out)

    def _spawn(self, cmd: list[str], out: IO[bytes] | None) -> Any:
        """Start ``python -m MODULE ARGS`` as a node process of its own session: forked
        from this launcher where it can (nodes/forked.py), else a new interpreter."""
        if self.fork and can_fork():
            try:
                return fork_node(cmd[2], cmd[3:], self.env, out, _die_with_parent)
            except OSError:  # no fork now (process limits): a new interpreter, as below
                pass
        return subprocess.Popen(cmd, env=self.env, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT if out else None,
                                start_new_session=True, preexec_fn=_new_node_process)

    def _failed(self) -> tuple[str, int] | None:
        for name, proc in self.procs.items():
            code = proc.poll()
            if code not in (None, 0) and name != 'plant' and name not in self.may_fail:
                return name, code
        return None

    def wait(self, timeout: float | None = None) -> GraphResult:
        """Wait for the scenario's end, stop the graph in order and return the exit codes.

        Raises GraphError if a node fails or ``timeout`` (s) passes first; the graph is
        stopped either way.
        """
        plant = self.procs['plant']
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while plant.poll() is None:
                failed = self._failed()
                if failed:
                    raise GraphError(f'{failed[0]} exited with status {failed[1]}'
                                     + self._log_tail(failed[0]))
                if deadline is not None and time.monotonic() > deadline:
                    raise GraphError(f'the run did not end within {timeout:g} s')
                time.sleep(0.05)
            if plant.returncode != 0:
                name = 'the composed graph (one process)' if self.composed else 'plant'
                raise GraphError(f'{name} exited with status {plant.returncode}'
                                 + self._log_tail('plant'))
            self._stop(('signal', 'controller'))
            recorder = self.procs.get('recorder')
            if recorder is not None:
                _wait(recorder, 5.0)
                self._stop(('recorder',))
                if recorder.returncode not in (0, None) and 'recorder' not in self.may_fail:
                    raise GraphError(f'recorder exited with status {recorder.returncode}'
                                     + self._log_tail('recorder'))
            return self._result()
        except GraphError as exc:
            notes = self.stop().notes
            raise GraphError('\n'.join([str(exc), *notes])) from None
        except BaseException:
            self.stop()
            raise

    def stop(self) -> GraphResult:
        """Stop every node (SIGINT in order, SIGKILL if one hangs); the bag is closed."""
        self._stop(STOP_ORDER)
        return self._result(interrupted=True)

    def _stop(self, names: tuple[str, ...], grace: float = 10.0) -> None:
        stop_in_order([(n, self.procs[n]) for n in names if n in self.procs], grace)

    def _result(self, interrupted: bool = False) -> GraphResult:
        for f in self._files:
            f.close()
        self._files.clear()
        if self._notes is None and self.procs and all(
                p.poll() is not None for p in self.procs.values()):
            self._notes = self._salvage()
        return GraphResult({n: p.returncode for n, p in self.procs.items()},
                           time.monotonic() - self.started_at, interrupted, dict(self.logs),
                           list(self._notes or ()), list(self._housekeeping))

    @property
    def notes(self) -> list[str]:
        """The bag's notes (GraphResult.notes) once every node has ended."""
        return list(self._notes or ())

    def _salvage(self) -> list[str]:
        """Once every node has ended: a bag its recorder did not close (killed) is rebuilt
        from the chunks on disk (io.recover_bag); what was done, a line each."""
        if 'recorder' not in self.nodes:
            return []
        bag = self.output
        if not bag.is_dir():
            return [f'no bag at {bag}: the recorder ended before it opened one (tick 0 '
                    'waits for its open bag, so no tick ran)']
        if (bag / 'metadata.yaml').is_file() or not any(bag.glob('*.mcap')):
            return []
        from hydrobench.io.bag import recover_bag
        from hydrobench.io.errors import BagError
        from hydrobench.io.info import bag_info

        flush = self.nodes['recorder'].get('flush_period', 1.0)
        try:
            count = recover_bag(bag)
            span = bag_info(bag).duration_ns / 1e9
        except BagError as exc:
            return [f'the recorder did not close {bag}, and it cannot be rebuilt: {exc}']
        return [f'the recorder did not close {bag} (killed?): rebuilt from the chunks on disk, '
                f'{count} messages over {span:.3f} s; what it had not flushed when it died '
                f'(at most its last {flush:g} s) is lost']

    def _log_tail(self, name: str, lines: int = 5) -> str:
        log = self.logs.get(name)
        if log is None or not log.exists():
            return ''
        tail = log.read_text(errors='replace').strip().splitlines()[-lines:]
        return ':\n' + '\n'.join(tail) if tail else ''

    def close(self) -> None:
        """Remove the temporary params file."""
        self._tmp.cleanup()

    def __enter__(self) -> Graph:
        """Start the graph."""
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop whatever still runs and clean up."""
        if any(p.poll() is None for p in self.procs.values()):
            self.stop()
        self._result()
        self.close()


def _die_with_parent() -> None:
    """In the child: get SIGTERM if the launcher dies (Linux), so no node is orphaned."""
    if sys.platform.startswith('linux'):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _new_node_process() -> None:
    """In a node process about to exec: SIGTERM when the launcher dies, and SIGINT and
    SIGTERM unblocked (``start`` blocks them in the launcher)."""
    _die_with_parent()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOPS)


def stop_in_order(procs: list[tuple[str, Any]], grace: float = 10.0) -> list[str]:
    """SIGINT to each named process; one still running ``grace`` s later is asked for its
    threads' stacks (STACKS_SIGNAL: into its log), then killed, with a line saying so.
    Returns the names of those killed."""
    for _, proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    killed = []
    for name, proc in procs:
        if not _wait(proc, grace):
            proc.send_signal(STACKS_SIGNAL)
            _wait(proc, 0.5)
            proc.kill()
            proc.wait()
            killed.append(name)
            print(f'hydrobench: {name} did not stop within {grace:g} s of SIGINT: killed '
                  "(its threads' stacks are at the end of its log)", file=sys.stderr,
                  flush=True)
    return killed


def _wait(proc: subprocess.Popen[bytes], timeout: float) -> bool:
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return False
    return True


def run_graph(scenario: Any, output: str | os.PathLike[str], mode: str = LOCKSTEP,
              **kwargs: Any) -> GraphResult:
    """Run ``scenario`` through the graph into the bag ``output``; Ctrl-C stops it cleanly."""
    timeout = kwargs.pop('timeout', None)
    kwargs.setdefault('fork', 'rclpy' not in sys.modules)
    graph = Graph(scenario, output, mode, **kwargs)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        try:  # a Ctrl-C while the nodes start stops those already started
            graph.start()
            return graph.wait(timeout)
        except KeyboardInterrupt:
            return graph.stop()
    finally:
        signal.signal(signal.SIGTERM, previous)
        graph.close()


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM of the launcher: stop the graph as Ctrl-C does."""
    del signum, frame
    raise KeyboardInterrupt
