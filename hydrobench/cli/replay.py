"""``hydrobench replay``: republish a bag with its recorded timing (see hydrobench.nodes.replay)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the replay subcommand to the ``hydrobench`` parser."""
    from hydrobench.nodes.replay import DESCRIPTION, add_arguments, cmd_replay

    rep = sub.add_parser('replay', help='republish a bag on its topics (like ros2 bag play)',
                         description=DESCRIPTION)
    add_arguments(rep)
    rep.set_defaults(func=cmd_replay)
