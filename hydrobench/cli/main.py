"""The ``hydrobench`` command: thin over the simulation, I/O and node layers.

Every failure the user can cause (bad configuration, bad file, failed solver)
ends with one ``hydrobench: error: ...`` message and exit code 2, never a
traceback; Ctrl-C closes what is being written and exits 130.
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
from collections.abc import Sequence
from importlib import import_module

from hydrobench.model.errors import HydrobenchError


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run a scenario offline into an MCAP bag (and optionally a plot)."""
    from hydrobench.simulation.runs import simulate

    run = simulate(args.scenario, method=args.method, input=args.input, input_map=args.map,
                   input_supply=args.input_supply, bag=args.output, overwrite=args.overwrite,
                   progress=False if args.quiet else None, keep=bool(args.plot))
    scenario = run.scenario
    if args.plot:
        from hydrobench.analysis.run_plot import plot_recording

        plot_recording(scenario, run.recording, args.plot)
    summary = {
        "scenario": scenario.file, "bag": str(run.bag), "plot": args.plot,
        "duration_s": scenario.duration, "samples": len(run.time),
    }
    if args.json:
        print(json.dumps(summary))
    elif not args.quiet:
        print(f"wrote {run.bag} ({summary['samples']} samples of {scenario.duration:g} s)"
              + (f" and {args.plot}" if args.plot else ""))
    return 0


VERB_GROUPS = {
    "graph": ("run", "node"),
    "data": ("import", "compare", "info"),
    "replay": ("replay",),
    "control": ("tune", "step-metrics", "thumb-rules", "bode", "natural-frequency",
                "volume-orifice", "sensitivity"),
    "valves": ("identify-relief", "valve-params", "valve-figures"),
    "hil": ("hil",),
    "fmu": ("export-fmu",),
    "fit": ("fit", "calibrate"),
    "solver": ("compile",),
}
"""The verbs each module of ``hydrobench.cli`` registers, in the order of ``--help``: a
verb's run imports only its own module (test_cli_startup checks the table)."""


def _groups_for(argv: Sequence[str] | None) -> list[str]:
    """The command groups to register: the verb's own, or all of them (``--help``)."""
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    if words and words[0] == "simulate":
        return []
    for group, verbs in VERB_GROUPS.items():
        if words and words[0] in verbs:
            return [group]
    return list(VERB_GROUPS)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``argv``'s subcommand (of every one without a verb)."""
    parser = argparse.ArgumentParser(prog="hydrobench",
                                     description="Emulated fluid-power test bench.")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scenario offline into an MCAP bag")
    sim.add_argument("scenario", help="scenario YAML file")
    sim.add_argument("-o", "--output", required=True, help="bag directory to write")
    sim.add_argument("--plot", help="also write a PNG of the scenario's panels (its plot: key)")
    sim.add_argument("--method", choices=("fixed", "adaptive"),
                     help="integrator (default: the bench file's solver.method)")
    sim.add_argument("--overwrite", action="store_true", help="replace an existing bag")
    sim.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    sim.add_argument("--json", action="store_true", help="print a JSON summary")
    sim.add_argument("--input", help="drive the valve command from a measurement (bag/CSV/.mat)")
    sim.add_argument("--map", help="mapping of --input (a CSV/.mat file, or other topics)")
    sim.add_argument("--input-supply", action="store_true",
                     help="also impose the measurement's supply pressure")
    sim.set_defaults(func=cmd_simulate)
    for group in _groups_for(argv):
        import_module(f"hydrobench.cli.{group}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hydrobench`` command.

    As the command itself (``argv`` None: the process ends next), the objects left are
    frozen out of the garbage collector: the collections of Python's shutdown then skip
    them (40 ms of a 0.4 s ``simulate``). What the modules hold is still freed and
    finalised as they are cleared; only objects in reference cycles are left to the OS,
    and every verb closes its files and bags itself before it returns. A caller passing
    ``argv`` keeps its collector as it was.
    """
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    try:
        return _run(args)
    finally:
        if argv is None:
            gc.freeze()


def _run(args: argparse.Namespace) -> int:
    """The verb's function; project errors, Ctrl-C and a closed pipe as exit codes."""
    try:
        return int(args.func(args))
    except HydrobenchError as exc:
        print(f"hydrobench: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hydrobench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
