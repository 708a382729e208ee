"""``hydrobench compile``: the solver compiled ahead of time, for start-up without numba."""

from __future__ import annotations

import argparse


def cmd_compile(args: argparse.Namespace) -> int:
    """Build the ahead-of-time solver library of this source (unless it is there)."""
    from hydrobench.solver.aot import build

    result = build(force=args.force)
    if args.quiet:
        return 0
    if result.built:
        print(f"compiled in {result.seconds:.1f} s: {result.path}")
    else:
        print(f"up to date: {result.path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the compile subcommand to the ``hydrobench`` parser."""
    comp = sub.add_parser(
        'compile', help='compile the solver ahead of time (fast start-up)',
        description='Compile the solver with numba ahead of time into the cache '
                    '(~/.cache/hydrobench/aot-*), so that simulate, run and the plant node '
                    'start without importing numba. Needs a C compiler; takes under a '
                    'minute once per source version. Without it everything still runs, '
                    'compiled by numba at start-up instead.')
    comp.add_argument('--force', action='store_true',
                      help='rebuild even if a library of this source is there')
    comp.add_argument('--quiet', action='store_true', help='print nothing on success')
    comp.set_defaults(func=cmd_compile)
