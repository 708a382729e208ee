"""Subcommands that start the ROS 2 node graph (``hydrobench run``, ``hydrobench node``)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the graph subcommands to the ``hydrobench`` parser."""
    del sub
