"""The test suite's DDS domains (conftest.hold_domains): two holders on one machine never
get the same domain, a freed domain can be held again, and a domain a live process is in
is not held."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import time
from pathlib import Path

import conftest
import pytest
from conftest import domains_in_use, hold_domains

HERE = Path(__file__).resolve().parent


def test_two_holders_get_different_domains_and_a_freed_one_is_free_again() -> None:
    first, free_first = hold_domains(2)
    second, free_second = hold_domains(1)
    assert len(set(first)) == 2 and not set(first) & set(second)
    assert all(20 <= d <= 99 for d in first + second)
    free_first()
    free_second()
    # another process sees the held ones as taken while this one holds them
    held, free = hold_domains(3)
    try:
        other = subprocess.run(
            [sys.executable, '-c', 'import sys; sys.path.insert(0, sys.argv[1]); '
             'from conftest import hold_domains; print(*hold_domains(3)[0])', str(HERE)],
            capture_output=True, text=True, check=True, timeout=60)
        assert not {int(d) for d in other.stdout.split()} & set(held)
    finally:
        free()


def test_a_domain_a_live_process_is_in_is_not_held(monkeypatch: pytest.MonkeyPatch) -> None:
    """A node a killed test run left behind keeps its domain taken after the run's lock
    went with it: hold_domains skips the domain of any live process's environment."""
    held, free = hold_domains(1)
    free()
    (domain,) = held
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain)}
    lingering = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'],
                                 env=env)
    try:
        deadline = time.monotonic() + 10.0
        while domain not in domains_in_use() and time.monotonic() < deadline:
            time.sleep(0.01)    # until the child's exec has set its environment
        assert domain in domains_in_use()
        # the next hold starts its search at that very domain
        monkeypatch.setattr(conftest, '_DOMAINS',
                            itertools.count((domain - 20 - os.getpid() * 7) % 80))
        taken, free = hold_domains(1)
        free()
        assert taken != [domain]
    finally:
        lingering.kill()
        lingering.wait()
    assert domain not in domains_in_use()
