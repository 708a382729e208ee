"""A third-party reader run in a child process, so that a crash on a damaged file is an error.

scipy's .mat v5 reader (compiled Cython) dereferences sizes it read from the file: a
damaged file can make it crash the whole process with a segmentation fault, which no
``except`` catches (found by tools/fuzz_inputs.py). :func:`isolated` runs such a read in a
child forked from this process (it inherits the imported modules, so it starts in
milliseconds) and hands back its result or its exception; a child that dies instead
becomes ``error(signal name)``. Where fork is missing (not Linux or macOS) the read runs
in this process.
"""

from __future__ import annotations

import faulthandler
import multiprocessing
import signal
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any


def _child(conn: Connection, function: Callable[..., Any], args: tuple[Any, ...]) -> None:
    faulthandler.disable()  # a crash is reported by the parent, in one line
    try:
        outcome: tuple[str, Any] = ('ok', function(*args))
    except BaseException as exc:  # noqa: BLE001 - handed back to the parent, raised there
        outcome = ('raised', exc)
    try:
        conn.send(outcome)
    except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
        conn.send(('raised', RuntimeError(f'{type(outcome[1]).__name__}: {exc}')))
    conn.close()


def isolated(function: Callable[..., Any], *args: Any,
             error: Callable[[str], Exception]) -> Any:
    """``function(*args)`` in a forked child: its result, or the exception it raised
    (raised here); if the child dies without either, ``error(how)`` is raised, ``how``
    naming the signal or the exit status."""
    if 'fork' not in multiprocessing.get_all_start_methods():
        return function(*args)
    context = multiprocessing.get_context('fork')
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(send, function, args), daemon=True)
    child.start()
    send.close()
    outcome: tuple[str, Any] | None = None
    try:
        outcome = receive.recv()
    except EOFError:  # the child's end closed without a word: it died
        pass
    finally:
        receive.close()
        child.join()
    if outcome is None:
        code = child.exitcode
        how = f'exit status {code}'
        if code is not None and code < 0:
            try:
                how = f'killed by {signal.Signals(-code).name}'
            except ValueError:
                how = f'killed by signal {-code}'
        raise error(how)
    kind, value = outcome
    if kind == 'raised':
        raise value
    return value
