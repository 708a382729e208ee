"""Shared parts of the property-based tests of bad input (test/test_fuzz_*.py).

The settings: a few hundred generated cases per surface in CI, derandomized and without an
example database, so that a run is the same run on every machine; ``HYDROBENCH_FUZZ_EXAMPLES``
(set by tools/fuzz_inputs.py) raises the count and lets ``--hypothesis-seed`` pick the cases.

The property: a reader or loader either returns or raises one of the project's own errors
(``HydrobenchError``), each of whose lines names the file (or key, or topic) it is about;
anything else (another exception type, a traceback-worthy crash, a hang) fails the test.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from hydrobench.model.errors import HydrobenchError

T = TypeVar('T')

EXAMPLES_ENV = 'HYDROBENCH_FUZZ_EXAMPLES'
CI_EXAMPLES = 200
HANG_S = 20


def fuzz_examples(ci_examples: int = CI_EXAMPLES, share: float = 1.0) -> int:
    """The cases of one test: ``ci_examples``, or ``share`` of the env var's count."""
    wanted = os.environ.get(EXAMPLES_ENV)
    return max(1, round(int(wanted) * share)) if wanted else ci_examples


def fuzz_settings(ci_examples: int = CI_EXAMPLES, share: float = 1.0) -> settings:
    """Hypothesis settings of one test: ``ci_examples`` cases, or ``share`` of the env
    var's count (a surface's main test takes all of them, its side tests a tenth)."""
    wanted = os.environ.get(EXAMPLES_ENV)
    return settings(
        max_examples=fuzz_examples(ci_examples, share),
        deadline=None,
        derandomize=not wanted,
        database=None,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                               HealthCheck.filter_too_much,
                               HealthCheck.function_scoped_fixture],
    )


def moved_line(draw: st.DrawFn, lines: list[str], i: int, op: str) -> bool:
    """Apply a line edit that moves lines (``op`` 'delete', 'dup' or 'swap', line ``i``)
    to ``lines`` in place; False for any other ``op``, which the caller applies."""
    if op == 'delete':
        del lines[i]
    elif op == 'dup':
        lines.insert(i, lines[i])
    elif op == 'swap':
        j = draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
    else:
        return False
    return True


class HangError(Exception):
    """A reader took longer than ``HANG_S`` on a small generated input (a hang)."""


def _alarm(signum: int, frame: object) -> None:
    raise HangError(f'no answer within {HANG_S} s')


def outcome(call: Callable[[], T], names: Iterable[str]) -> T | HydrobenchError:
    """``call()``'s result, or the HydrobenchError it raised once checked: not empty, and
    every line names one of ``names`` (file, key or topic); other exceptions propagate."""
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(HANG_S)
    try:
        return call()
    except HydrobenchError as exc:
        check_message(exc, names)
        return exc
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def check_message(exc: HydrobenchError, names: Iterable[str]) -> None:
    """Every line of ``exc`` is a non-empty sentence naming one of ``names``.

    A ConfigError lists one issue per line (each ``file: key: problem``); every other
    error is a single line.
    """
    from hydrobench.config.errors import ConfigError

    text = str(exc)
    lines = text.split('\n')
    wanted = [n for n in names if n]
    assert text.strip(), f'{type(exc).__name__} without a message'
    assert 'Traceback' not in text, text
    if not isinstance(exc, ConfigError):
        assert len(lines) == 1, f'{type(exc).__name__} over {len(lines)} lines:\n{text}'
    for line in lines:
        assert line.strip(), f'an empty line in:\n{text}'
        assert any(n in line for n in wanted), f'names none of {wanted}: {line!r}'


# ---- values a user might type wrongly -------------------------------------------------------

JUNK_TEXT = ['', ' ', 'nan', 'NaN', 'inf', '-inf', '1e400', '-1e400', '1e-400', 'x', 'bar',
             '12 furlongs', '3 bar/s', '5 l/min/', 'ü', '∞', '\x00', '\t', '"', "'", ';', ',',
             '1,5', '1.5.5', '--1', '0x10', '1_000', 'true', 'null', '~', '[1, 2', '{a: 1',
             '&a', '*a', '!!python/object:os.system', '%YAML 1.1', '---', '...', '- 1',
             '1e308 bar', '-0', '0 mm', '10 V', '1e9 l/min', '-5 bar', 'NaN bar']

JUNK_NUMBERS = [0.0, -0.0, -1.0, 1e-300, -1e-300, 1e300, -1e300, float('nan'), float('inf'),
                float('-inf'), 2**63, -2**63, 2**64 + 1, 10**400, 1e16, 0.5]


def junk_values() -> st.SearchStrategy[Any]:
    """Wrong values of every YAML type: junk text, extreme numbers, lists, maps, None."""
    scalars = st.one_of(
        st.sampled_from(JUNK_TEXT),
        st.sampled_from(JUNK_NUMBERS),
        st.booleans(),
        st.none(),
        st.integers(),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=12),
    )
    return st.recursive(scalars, lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.text(max_size=6), st.integers()), inner, max_size=3)),
        max_leaves=6)


def junk_cells() -> st.SearchStrategy[str]:
    """What a wrong cell of a text export may hold."""
    return st.one_of(st.sampled_from(JUNK_TEXT), st.text(max_size=10),
                     st.floats().map(repr), st.integers().map(str))


def byte_mutations(data: bytes) -> st.SearchStrategy[bytes]:
    """``data`` with bytes deleted, duplicated, truncated, overwritten or inserted."""
    n = len(data)
    pos = st.integers(0, max(n - 1, 0))
    span = st.integers(1, max(1, min(n, 256)))
    blob = st.binary(min_size=1, max_size=64)
    return st.one_of(
        pos.map(lambda i: data[:i]),                                      # truncated
        st.tuples(pos, span).map(lambda a: data[:a[0]] + data[a[0] + a[1]:]),    # deleted
        st.tuples(pos, span).map(lambda a: data[:a[0] + a[1]] + data[a[0]:]),    # duplicated
        st.tuples(pos, blob).map(lambda a: data[:a[0]] + a[1] + data[a[0] + len(a[1]):]),
        st.tuples(pos, blob).map(lambda a: data[:a[0]] + a[1] + data[a[0]:]),    # inserted
        st.tuples(pos, st.integers(0, 7)).map(                                 # one bit
            lambda a: data[:a[0]] + bytes([data[a[0]] ^ (1 << a[1])]) + data[a[0] + 1:]
            if n else data),
    )


def several_byte_mutations(data: bytes, most: int = 3) -> st.SearchStrategy[bytes]:
    """One to ``most`` byte mutations applied in turn."""
    strategy = byte_mutations(data)
    for _ in range(most - 1):
        strategy = st.one_of(strategy, strategy.flatmap(byte_mutations))
    return strategy
