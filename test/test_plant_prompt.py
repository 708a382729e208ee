"""Tick 0 of a lockstep closed loop (nodes/plant_prompt.py): when its state goes out again,
and which of the answers it takes."""

from __future__ import annotations

from hydrobench.nodes.plant_prompt import PROMPT_NS, QUIET_NS, FirstCommand

MS = 1_000_000


def test_no_repeat_before_the_prompt_time_or_once_a_command_came() -> None:
    first = FirstCommand(enabled=True)
    published = 1_000 * MS
    assert not first.repeat_due(published + PROMPT_NS - 1, 0, published)
    assert first.repeat_due(published + PROMPT_NS, 0, published)
    # the next repeat counts from this one, not from the first publication
    assert not first.repeat_due(published + 2 * PROMPT_NS - 1, 0, published)
    assert first.repeat_due(published + 2 * PROMPT_NS, 0, published)
    assert first.repeats == 2
    assert not first.repeat_due(published + 10 * PROMPT_NS, 1, published)  # one came


def test_a_disabled_or_ended_prompt_never_repeats_nor_holds() -> None:
    for first in (FirstCommand(enabled=False), FirstCommand(enabled=True)):
        first.end()
        assert not first.repeat_due(10 * PROMPT_NS, 0, 0)
        assert not first.holding


def test_after_a_repeat_the_last_answer_is_taken_once_they_are_quiet() -> None:
    first = FirstCommand(enabled=True)
    assert not first.holding  # before any repeat, a command goes straight to tick 0
    assert first.repeat_due(PROMPT_NS, 0, 0)
    assert first.holding
    first.hold(b'a', 1.5, 300 * MS)
    first.hold(b'b', 1.5, 320 * MS)
    assert first.surplus == 1
    assert first.settled(320 * MS + QUIET_NS - 1) is None  # not quiet yet
    assert first.settled(320 * MS + QUIET_NS) == (b'b', 1.5)
    assert first.dropped == 1 and first.done and not first.holding
    assert first.settled(10 * QUIET_NS) is None  # taken once
