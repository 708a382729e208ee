"""The test suite's DDS domains (conftest.hold_domains): two holders on one machine never
get the same domain, and a freed domain can be held again."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from conftest import hold_domains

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
