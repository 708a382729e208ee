"""Lockstep, closed loop: tick 0's state is sent again while no command has come back.

In lockstep the plant publishes tick k's state and waits for its command; the k-th command
received belongs to tick k. Tick 0 waits until the plant's own side of each match exists:
its state writer has matched the controller's reader and its command reader the
controller's writer. The controller's side may lag (its process starved on a loaded
machine), and an ordinary controller that publishes as soon as it has a state does not
wait for it:

* a command its writer sends before that writer has matched the plant's reader is lost
  (volatile durability: a late-joining reader is sent nothing from before);
* a setpoint the controller's reader takes before it matched the plant's writer comes later
  (the writer sends it again at its next heartbeat), after the state: a controller that
  answers a state only once it has a setpoint sends nothing.

Either way no command comes for tick 0, and after ``lockstep_timeout`` the plant would hold
0 V and run on freely, a different run from the offline one. So while no command at all
has arrived, tick 0's joint state goes out again every PROMPT_NS, the same message and
stamp (the recorder takes it from the bulk feed, where it is not repeated). A controller
may then answer more than one of them. Once a command has come after a repeat, the plant
waits until none has come for QUIET_NS and takes the last (they answer the same state and
setpoint, so they are the same value); the others are dropped, and counted. Only tick 0
needs this: from its first command on, every writer the controller has is matched.
No ROS import here: the plant node drives it.
"""

from __future__ import annotations

PROMPT_NS = 200_000_000
"""Tick 0's state goes out again after this long without any command, ns."""
QUIET_NS = 100_000_000
"""After a repeat, the command of tick 0 is taken once none has come for this long, ns."""


class FirstCommand:
    """Tick 0 of a lockstep closed loop: when to repeat its state, which command to take."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.sent_ns = 0
        self.repeats = 0
        """How often tick 0's state went out again."""
        self.dropped = 0
        """Answers to the repeats that were not taken (tick 0 takes one)."""
        self.answers: list[tuple[bytes, float]] = []
        """The commands held for tick 0 since a repeat: (CDR, value)."""
        self.last_answer_ns = 0
        self.done = not enabled

    @property
    def surplus(self) -> int:
        """Commands beyond the one tick 0 takes, so far."""
        return max(0, len(self.answers) - 1)

    @property
    def holding(self) -> bool:
        """Whether a command now arriving is held for tick 0 (a repeat went out)."""
        return not self.done and self.repeats > 0

    def hold(self, raw: bytes, value: float, now_ns: int) -> None:
        """Keep one command that answers tick 0's state (or a repeat of it)."""
        self.answers.append((raw, value))
        self.last_answer_ns = now_ns

    def repeat_due(self, now_ns: int, received: int, published_ns: int) -> bool:
        """Whether tick 0's state, first sent at ``published_ns``, should go out again now
        (``received``: commands so far); counts the repeat if so."""
        if self.done or received or now_ns - max(self.sent_ns, published_ns) < PROMPT_NS:
            return False
        self.repeats += 1
        self.sent_ns = now_ns
        return True

    def settled(self, now_ns: int) -> tuple[bytes, float] | None:
        """The command tick 0 takes, once the answers have gone quiet (then done)."""
        if self.done or not self.answers or now_ns - self.last_answer_ns < QUIET_NS:
            return None
        self.done = True
        self.dropped = len(self.answers) - 1
        return self.answers[-1]

    def end(self) -> None:
        """Tick 0 is past (its command came before any repeat, or the plant ran on)."""
        self.done = True
