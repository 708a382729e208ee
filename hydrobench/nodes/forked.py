"""Node processes forked from the launcher, which imported rclpy and the nodes once.

A node process started with ``python -m hydrobench.nodes.NAME`` spends 0.3-0.4 s of CPU
importing rclpy, the message packages, numpy and hydrobench before it builds its node;
four of them at once on two cores were most of ``hydrobench run``'s time to tick 0. The
launcher imports the planned nodes' modules once and forks each node process from itself
(:func:`fork_node`): the child starts with every module loaded, then does what its own
process would do (new session, SIGTERM when the launcher dies, its log file, the node's
environment, ``main(argv)``) and leaves with ``os._exit``, never returning into the
launcher's code. Before its first fork the launcher also does once what each child's
build would otherwise repeat (:func:`warm_up`): the message and service type supports are
loaded and rclpy's logger finds every module's file mapped. The launcher's objects are
frozen out of the garbage collector across each fork (``gc.freeze``): a child's first full
collection would otherwise walk, and so copy page by page, everything it inherited (38 ms
of CPU in the recorder's build, forked after the rosbags imports); the launcher unfreezes
its own at once.

rclpy is initialised only in the children, so no DDS thread exists when the launcher
forks; a launcher with other threads (hil's judging) or off Linux starts the nodes as new
interpreters instead (:func:`can_fork`, ``HYDROBENCH_FORK=0`` too).
"""

from __future__ import annotations

import gc
import inspect
import os
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from importlib import import_module
from typing import IO

STACKS_SIGNAL = signal.SIGUSR1
"""Makes a node process write every thread's stack to its stderr, its log
(``common.run`` registers it with faulthandler): the launcher sends it to a node that did
not stop when asked, before it kills it."""


def can_fork() -> bool:
    """Whether this process may fork node processes: Linux, no other Python thread, and
    ``HYDROBENCH_FORK`` not 0."""
    return (sys.platform.startswith('linux') and threading.active_count() == 1
            and os.environ.get('HYDROBENCH_FORK', '1').lower() not in ('0', 'no', 'false'))


class ForkedProcess:
    """The part of ``subprocess.Popen`` the launcher uses, for a forked child."""

    def __init__(self, pid: int, args: Sequence[str]) -> None:
        self.pid = pid
        self.args = list(args)
        self.returncode: int | None = None

    def poll(self) -> int | None:
        """The exit code if the child has ended (negative: killed by that signal), else None."""
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere: ended, status unknown
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the child's end; ``subprocess.TimeoutExpired`` after ``timeout`` s."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            time.sleep(0.005)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the child unless it has ended."""
        if self.poll() is None:
            os.kill(self.pid, signum)

    def terminate(self) -> None:
        """SIGTERM."""
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        """SIGKILL."""
        self.send_signal(signal.SIGKILL)


_CAUGHT = (signal.SIGALRM, signal.SIGHUP, signal.SIGUSR1, signal.SIGUSR2, signal.SIGCHLD)
"""Signals whose launcher handler (if it set one) a forked node resets to the default."""

_scanned: set[str] = set()
"""Modules whose message classes ``warm_up`` has loaded."""


def warm_up() -> None:
    """Load the type support of every ROS message and service class imported so far and
    map every module to its file (what ``inspect.getmodule`` caches): a child's build then
    finds them done, instead of each of four children spending 0.1-0.15 s on them at once.
    rclpy's logger calls ``inspect.getframeinfo`` at its first message, which maps every
    loaded module's file (0.06-0.09 s with numpy in). Modules seen by an earlier call are
    skipped. What a node imports only for its build (the recorder's bag writer) is left to
    the child, after its subscriptions exist: DDS discovers them meanwhile.
    """
    from rclpy.type_support import check_for_type_support

    for name, module in list(sys.modules.items()):
        if name in _scanned or module is None:
            continue
        _scanned.add(name)
        if not any(f'.{kind}._' in name for kind in ('msg', 'srv')):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, type) and getattr(value, '_TYPE_SUPPORT', 0) is None:
                try:
                    check_for_type_support(value)
                except Exception:  # noqa: BLE001 - a child would meet (and report) it itself
                    continue
    inspect.getmodule(sys._getframe())


def fork_node(module: str, argv: Sequence[str], env: Mapping[str, str], out: IO[bytes] | None,
              in_child: Callable[[], None]) -> ForkedProcess:
    """Run ``module.main(argv)`` in a child forked from this process, as its own session,
    with stdin from /dev/null, stdout and stderr into ``out`` (else this process's), the
    environment ``env``, and ``in_child()`` called first."""
    entry = import_module(module)
    warm_up()
    sys.stdout.flush()
    sys.stderr.flush()
    gc.freeze()
    # no signal between the fork and the child's own handlers: one would run the
    # launcher's handler in the child (a Ctrl-C there raised KeyboardInterrupt into the
    # launcher's code, which the child then ran as a second launcher); a signal sent to
    # the child meanwhile waits until its handlers are set
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, signal.valid_signals())
    pid = os.fork()
    if pid:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        gc.unfreeze()
        return ForkedProcess(pid, [sys.executable, '-m', module, *argv])
    code = 1
    try:
        os.setsid()
        in_child()
        for signum in _CAUGHT:  # the launcher's Python handlers are not the node's
            if callable(signal.getsignal(signum)):
                signal.signal(signum, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        # the launcher may block SIGINT/SIGTERM while it starts the nodes: not the node
        signal.pthread_sigmask(signal.SIG_SETMASK, mask - {signal.SIGINT, signal.SIGTERM})
        stdin = os.open(os.devnull, os.O_RDONLY)
        os.dup2(stdin, 0)
        os.close(stdin)
        if out is not None:
            os.dup2(out.fileno(), 1)
            os.dup2(out.fileno(), 2)
        for stream in (sys.stdout, sys.stderr):
            stream.reconfigure(write_through=True)  # type: ignore[union-attr]
        os.environ.clear()
        os.environ.update(env)
        sys.argv = [entry.__file__ or module, *argv]
        result = entry.main(list(argv))
        code = result if isinstance(result, int) else 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except KeyboardInterrupt:
        code = 130
    except BaseException:  # anything else: shown in the node's log, as a process would
        traceback.print_exc()
        code = 1
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
