"""A bound on a node process's ROS teardown: past it the process exits with its status.

When a node's work is done (its ``exit:`` line logged, its bag closed), what is left is
rclpy's teardown: the executor, the node, the context. Now and then (about one pass in five
of the live-graph tests, a peer SIGKILLed or ending at the same moment) that teardown never
returned: the main thread blocked inside ``Node.destroy_node`` in rcl's C++, and the launcher
killed the process 10 s later, so a run that had recorded everything ended as a failure.

The blocked call holds the interpreter lock, so no Python thread or signal handler can end
the wait. :func:`bounded` arms a kernel timer instead, whose expiry runs ``_exit(status)`` in
a thread that libc starts (``timer_create`` with ``SIGEV_THREAD``): no Python runs in it.
Shortly before, faulthandler (also a C thread) writes every thread's stack to stderr, the
node's log, which then says where the teardown hung. A teardown that ends in time cancels
both. Off Linux, or if the timer cannot be made, faulthandler alone ends the process, with
status 1. No ROS import here.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import faulthandler
import sys
from collections.abc import Iterator

TEARDOWN_BOUND_S = 3.0
"""How long a node process's ROS teardown may take before the process exits, s. A normal
teardown takes 0.01-1 s (the executor's shutdown waits up to 1 s)."""

STACKS_BEFORE_S = 0.5
"""The stacks are written this long before the bound, s."""

_SIGEV_THREAD = 2
_CLOCK_MONOTONIC = 1


class _SigEvent(ctypes.Structure):
    """Linux ``struct sigevent`` (64 bytes): the value, signal, kind and thread function."""

    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int),
                ('notify', ctypes.c_int), ('function', ctypes.c_void_p),
                ('attribute', ctypes.c_void_p), ('pad', ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [('sec', ctypes.c_long), ('nsec', ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [('interval', _TimeSpec), ('value', _TimeSpec)]


def _libc() -> ctypes.CDLL | None:
    """The C library holding ``timer_create`` (libc since glibc 2.34, librt before)."""
    for name in (None, ctypes.util.find_library('rt')):
        try:
            lib = ctypes.CDLL(name, use_errno=True)
            lib.timer_create  # noqa: B018 - an AttributeError if this one lacks it
            return lib
        except (OSError, AttributeError):
            continue
    return None


def _exit_timer(status: int, seconds: float) -> tuple[ctypes.CDLL, ctypes.c_void_p] | None:
    """A kernel timer that runs ``_exit(status)`` after ``seconds`` (None if not possible).

    ``SIGEV_THREAD`` calls its function with the event's value (a ``union sigval``, passed
    as one register on x86-64 and aarch64), here the status, so the function can be
    ``_exit`` itself."""
    if not sys.platform.startswith('linux'):
        return None
    lib = _libc()
    if lib is None:
        return None
    event = _SigEvent(value=status & 0xFF, notify=_SIGEV_THREAD,
                      function=ctypes.cast(lib._exit, ctypes.c_void_p).value)
    timer = ctypes.c_void_p()
    if lib.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        return None
    whole = int(seconds)
    when = _ITimerSpec(value=_TimeSpec(whole, int((seconds - whole) * 1e9)))
    if lib.timer_settime(timer, 0, ctypes.byref(when), None) != 0:
        lib.timer_delete(timer)
        return None
    return lib, timer


@contextlib.contextmanager
def bounded(status: int, seconds: float | None = None) -> Iterator[None]:
    """Inside the block, the process exits with ``status`` (0-255) once ``seconds``
    (default TEARDOWN_BOUND_S) have passed, however the main thread is blocked; its threads'
    stacks go to stderr first. For a node process's teardown only: the exit skips
    everything after it."""
    if seconds is None:
        seconds = TEARDOWN_BOUND_S
    faulthandler.dump_traceback_later(max(seconds - STACKS_BEFORE_S, 0.05), exit=False)
    timer = _exit_timer(status, seconds)
    if timer is None:  # faulthandler alone: status 1
        faulthandler.cancel_dump_traceback_later()
        faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        if timer is not None:
            lib, handle = timer
            lib.timer_delete(handle)
