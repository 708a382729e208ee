"""Fast DDS shared-memory files that dead processes left behind, removed before a graph
starts (``Graph.start``) so that a node killed once cannot hang every later run.

Fast DDS, the default middleware, keeps its shared-memory transport in /dev/shm:

- a segment per participant, ``fastdds_<16 hex digits>``, with the lock file
  ``..._el`` that its process holds (``flock``) while it lives;
- ports, ``fastdds_port<N>``, each with a named semaphore ``sem.fastdds_port<N>_mutex``
  and, while the port's listener lives, its lock file ``fastdds_port<N>_el`` (or
  ``_sl``). The port numbers are shared by every DDS domain of the machine.

A process killed with SIGKILL removes none of them. Measured (2026-12-25, after a day of
the kill matrix, test/test_graph_kill_matrix.py): 3,600 dead segments (1.9 GB of memory),
and port 7003 left by a node killed while it opened it, without any lock file, on which
every participant created afterwards, in any domain, waited for ever in its creation
(rclpy's ``Node()``; the main thread in a sleep loop): every later run's nodes hung
until their start-up timeout. Removing that port's two files ended it.

Fast DDS's own ``fastdds shm clean`` removes the segments and ports whose lock files
nobody holds. :func:`clean_dead_files` does that too, and also removes a port that has no
lock file and that no live process has open; each file only once it is older than
GRACE_S, since a participant that is creating its files takes their lock within
milliseconds. A file another user's process holds, or that cannot be removed, stays.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hydrobench.nodes.dds_profile import uses_fast_dds

SHM_DIR = Path("/dev/shm")
"""Where Fast DDS keeps its shared memory on Linux."""
GRACE_S = 10.0
"""A file younger than this (s) is never taken for dead (module docstring)."""
_SEGMENT_LOCK = re.compile(r"^fastdds_[0-9a-f]{16}_el$")
_PORT = re.compile(r"^fastdds_port(\d{1,5})$")


@dataclass(frozen=True)
class Cleaned:
    """What :func:`clean_dead_files` removed: dead participants' segments and ports."""

    segments: int = 0
    ports: int = 0

    def __bool__(self) -> bool:
        return bool(self.segments or self.ports)


def clean_before_start(environ: Mapping[str, str]) -> str:
    """:func:`clean_dead_files` of SHM_DIR before a graph whose processes have ``environ``
    starts (only under Fast DDS); the line that says what went ('' if nothing)."""
    if not uses_fast_dds(environ):
        return ''
    cleaned = clean_dead_files()
    if not cleaned:
        return ''
    return (f'removed the shared memory dead DDS processes had left in {SHM_DIR} '
            f'({cleaned.segments} participant segment(s), {cleaned.ports} port(s)): a port '
            'a killed node left can hang every later node')


def _held(path: Path) -> bool:
    """Whether a live process holds ``path``'s lock (so that its owner lives)."""
    try:
        with path.open("ab") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    return False


def _old(path: Path, now: float) -> bool:
    try:
        return now - path.stat().st_mtime > GRACE_S
    except OSError:
        return False


def _open_files(directory: Path) -> set[str]:
    """Names of the files in ``directory`` that live processes have open (those whose
    /proc/<pid>/fd can be read)."""
    names: set[str] = set()
    prefix = f"{directory}/"
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        try:
            entries = list(fd_dir.iterdir())
        except OSError:
            continue
        for entry in entries:
            try:
                target = os.readlink(entry)
            except OSError:
                continue
            if target.startswith(prefix):
                names.add(target[len(prefix):])
    return names


def _remove(*paths: Path) -> None:
    for path in paths:
        try:
            path.unlink()
        except OSError:
            pass


def clean_dead_files(directory: Path | None = None) -> Cleaned:
    """Remove the Fast DDS shared-memory files of dead processes from ``directory``
    (default SHM_DIR; module docstring); returns how many segments and ports went."""
    directory = SHM_DIR if directory is None else directory
    try:
        names = set(os.listdir(directory))
    except OSError:
        return Cleaned()
    now = time.time()
    segments = 0
    for name in sorted(n for n in names if _SEGMENT_LOCK.match(n)):
        lock = directory / name
        if _old(lock, now) and not _held(lock):
            _remove(directory / name[:-3], lock)
            segments += 1
    ports = 0
    in_use: set[str] | None = None
    for name in sorted(n for n in names if _PORT.match(n)):
        segment = directory / name
        locks = [directory / f"{name}{s}" for s in ("_el", "_sl") if f"{name}{s}" in names]
        if not _old(segment, now) or any(_held(lock) for lock in locks):
            continue
        if not locks:
            in_use = _open_files(directory) if in_use is None else in_use
            if name in in_use:
                continue
        _remove(segment, *locks, directory / f"sem.{name}_mutex")
        ports += 1
    return Cleaned(segments, ports)
