"""Persistent composed-graph processes: import once, run many graphs one after another.

A ``GraphWorker`` is a ``python -m hydrobench.nodes.composed --serve`` process started
ahead of time (its imports of rclpy, the kernels and scipy, about 2 s, overlap with the
caller's own work); each ``run`` hands it one composed graph (the arguments, environment and
log file of ``hydrobench run --composed``) and returns a ``WorkerRun``, which ``Graph`` and
the HIL runner treat as the graph's process (``poll``, ``wait``, ``send_signal``, ``kill``).
A worker killed (a graph that would not stop) is started again for the next graph. No ROS
import here: this module is plain process management.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

from hydrobench.model.errors import HydrobenchError


class WorkerRun:
    """One graph in a worker, seen as a process: ``returncode`` once the graph has ended."""

    def __init__(self, proc: subprocess.Popen[bytes]) -> None:
        self._proc = proc
        self.pid = proc.pid
        self.returncode: int | None = None
        self._ended = threading.Event()

    def _end(self, code: int) -> None:
        if self.returncode is None:
            self.returncode = code
        self._ended.set()

    def poll(self) -> int | None:
        """The graph's exit status, or None while it runs."""
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the graph's end (``subprocess.TimeoutExpired`` after ``timeout`` s)."""
        if not self._ended.wait(timeout):
            raise subprocess.TimeoutExpired(['composed graph'], timeout or 0.0)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, signum: int) -> None:
        """SIGINT/SIGTERM: the graph stops in order (the worker stays)."""
        if self.returncode is None and self._proc.poll() is None:
            os.kill(self._proc.pid, signum)

    def terminate(self) -> None:
        """As SIGTERM to the graph's own process."""
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        """Kill the worker with its graph (a new worker serves the next graph)."""
        if self._proc.poll() is None:
            self._proc.kill()


class GraphWorker:
    """One persistent composed-graph process; ``run`` one graph at a time, then ``close``."""

    def __init__(self, env: Mapping[str, str]) -> None:
        self.env = dict(env)
        self._proc: subprocess.Popen[bytes] | None = None
        self._run: WorkerRun | None = None
        self._spawn()

    def _spawn(self) -> None:
        from hydrobench.nodes.graph import _die_with_parent

        self._proc = subprocess.Popen(
            [sys.executable, '-m', 'hydrobench.nodes.composed', '--serve'], env=self.env,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, start_new_session=True,
            preexec_fn=_die_with_parent)
        threading.Thread(target=self._answers, args=(self._proc,), daemon=True).start()

    def _answers(self, proc: subprocess.Popen[bytes]) -> None:
        out: IO[bytes] | None = proc.stdout
        assert out is not None
        for line in out:
            self._ended(proc, int(json.loads(line)['code']))
        self._ended(proc, proc.wait())  # the worker has gone: so has the graph it ran

    def _ended(self, proc: subprocess.Popen[bytes], code: int) -> None:
        run = self._run
        if run is not None and run._proc is proc:
            self._run = None
            run._end(code)

    def run(self, argv: Sequence[str], env: Mapping[str, str], log: Path) -> WorkerRun:
        """Start ``python -m hydrobench.nodes.composed ARGV`` (as a process would) in the
        worker with environment ``env``, its output appended to ``log``."""
        if self._run is not None:
            raise HydrobenchError('this graph worker is still running a graph')
        if self._proc is None or self._proc.poll() is not None:
            self._spawn()
        assert self._proc is not None and self._proc.stdin is not None
        run = self._run = WorkerRun(self._proc)
        request = {'argv': list(argv), 'env': dict(env), 'log': str(log)}
        try:
            self._proc.stdin.write((json.dumps(request) + '\n').encode())
            self._proc.stdin.flush()
        except OSError:
            self._proc.kill()  # the answer thread ends the run with the worker's status
        return run

    def close(self, timeout: float = 5.0) -> None:
        """End the worker (after its graph, if one still runs)."""
        proc = self._proc
        if proc is None:
            return
        if proc.stdin is not None:
            try:
                proc.stdin.close()
            except OSError:
                pass
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        self._proc = None

    def discard(self) -> None:
        """End the worker now, unused (no graph to finish)."""
        if self._proc is not None:
            self._proc.kill()
            self._proc.wait()
            self._proc = None
