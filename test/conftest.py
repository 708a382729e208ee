"""Shared fixtures of the test suite."""

from __future__ import annotations

import copy
import fcntl
import itertools
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

_DOMAINS = itertools.count()
DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'hydrobench-test-domains'
"""One lock file per DDS domain a test holds: test runs side by side on one machine (two
suites, a pass-rate script beside a suite) never share a domain, where a domain picked
from the process id alone was shared now and then, and one run's nodes took the other's
messages."""


def domains_in_use() -> set[int]:
    """The ROS_DOMAIN_IDs in the environments of this user's other live processes
    (/proc/<pid>/environ). A lock goes with the test process that held it, but the node
    processes a killed test run started can outlive it, still in that domain: such a
    domain is not free even though its lock is."""
    used: set[int] = set()
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / 'environ').read_bytes()
        except OSError:  # gone meanwhile, or another user's
            continue
        for item in environ.split(b'\0'):
            if item.startswith(b'ROS_DOMAIN_ID='):
                value = item[len(b'ROS_DOMAIN_ID='):]
                if value.isdigit():
                    used.add(int(value))
    return used


def hold_domains(count: int) -> tuple[list[int], Callable[[], None]]:
    """``count`` DDS domains in 20..99 no other test on this machine holds (an exclusive
    ``flock`` each, which goes with the process) and no other live process is in
    (:func:`domains_in_use`), and the function that frees them. Domains stay clear of
    the ids above 101 that can collide with ephemeral ports."""
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    start = os.getpid() * 7 + next(_DOMAINS)
    held: list[tuple[int, Any]] = []
    for _ in range(200):  # twice round: a domain a finished test freed meanwhile
        in_use = domains_in_use()
        for step in range(80):
            if len(held) == count:
                break
            domain = 20 + (start + step) % 80
            if any(d == domain for d, _ in held) or domain in in_use:
                continue
            handle = (DOMAIN_LOCKS / f'{domain}.lock').open('w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            held.append((domain, handle))
        if len(held) == count:
            break
        time.sleep(0.05)
    else:
        raise RuntimeError(f'no {count} free DDS domains in 20..99 ({DOMAIN_LOCKS})')

    def free() -> None:
        for _, handle in held:
            handle.close()  # closing drops the lock

    return [d for d, _ in held], free


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, str]]:
    """DDS for one test: a ROS_DOMAIN_ID of its own on this machine (``hold_domains``),
    loopback only. The variables are set in os.environ (for processes the test starts) and
    returned."""
    (domain,), free = hold_domains(1)
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
    try:
        yield {k: os.environ[k] for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    finally:
        free()


@pytest.fixture
def spare_domain() -> Iterator[int]:
    """One more DDS domain of the test's own (a second job of a parallel HIL run)."""
    (domain,), free = hold_domains(1)
    try:
        yield domain
    finally:
        free()


REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'
SCENARIOS = CONFIG / 'scenarios'


@pytest.fixture(scope='session')
def shipped_bench() -> dict[str, Any]:
    """The validated SI bench of config/bench.yaml."""
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load

    return load(CONFIG / 'bench.yaml', BENCH)


@pytest.fixture()
def bench(shipped_bench: dict[str, Any]) -> dict[str, Any]:
    """A private, modifiable copy of the shipped bench."""
    return copy.deepcopy(shipped_bench)


def pytest_sessionstart(session: pytest.Session) -> None:
    """Remove the shared memory that dead DDS processes left (nodes/dds_shm.py) before
    any test makes a DDS participant: a port a killed node left can hang every later
    node, and the in-process tests do not start through the launcher, which cleans too."""
    from hydrobench.nodes.dds_shm import clean_dead_files

    clean_dead_files()
