"""The ``hydrobench`` command: thin over the simulation, I/O and node layers.

Every failure the user can cause (bad configuration, bad file, failed solver)
ends with one ``hydrobench: error: ...`` message and exit code 2, never a
traceback; Ctrl-C closes what is being written and exits 130.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from hydrobench.model.errors import HydrobenchError


def prepare_output(path: Path, overwrite: bool) -> None:
    """Make room for a bag directory at ``path``."""
    if path.exists():
        if not overwrite:
            raise HydrobenchError(f"{path} exists; remove it or pass --overwrite")
        if not (path / "metadata.yaml").exists() and any(path.iterdir()):
            raise HydrobenchError(f"{path} exists and is not a bag; not overwriting it")
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run a scenario offline into an MCAP bag (and optionally a plot)."""
    from hydrobench.config.scenario import load_scenario
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_sample
    from hydrobench.simulation.offline import run

    scenario = load_scenario(args.scenario)
    if args.input:
        from hydrobench.simulation.measured_input import prepare_input

        scenario, run = prepare_input(scenario, args.input, args.map, supply=args.input_supply)
    out = Path(args.output)
    prepare_output(out, args.overwrite)
    actuator = scenario.actuator
    with BagWriter(out, custom_data={"hydrobench.scenario": scenario.name}) as writer:
        def sink(t_ns: int, sample, setpoint) -> None:  # noqa: ANN001
            write_sample(writer, t_ns, sample, actuator, setpoint)

        recording = run(scenario, sink=sink, method=args.method,
                        progress=False if args.quiet else None)
    if args.plot:
        from hydrobench.analysis.run_plot import plot_bag

        plot_bag(out, args.plot, title=f"{scenario.name}: {scenario.description}".strip(": "),
                 p_atm=scenario.bench["fluid"]["atmospheric_pressure"])
    summary = {
        "scenario": scenario.file, "bag": str(out), "plot": args.plot,
        "duration_s": scenario.duration, "samples": len(recording["time"]),
    }
    if args.json:
        print(json.dumps(summary))
    elif not args.quiet:
        print(f"wrote {out} ({summary['samples']} samples of {scenario.duration:g} s)"
              + (f" and {args.plot}" if args.plot else ""))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="hydrobench",
                                     description="Emulated fluid-power test bench.")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scenario offline into an MCAP bag")
    sim.add_argument("scenario", help="scenario YAML file")
    sim.add_argument("-o", "--output", required=True, help="bag directory to write")
    sim.add_argument("--plot", help="also write a PNG of pA, pB, x and the command")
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
    for register in _extensions():
        register(sub)
    return parser


def _extensions():  # noqa: ANN202
    """``register(subparsers)`` functions of the command groups kept in their own modules."""
    from hydrobench.cli import control as cli_control
    from hydrobench.cli import data as cli_data
    from hydrobench.cli import fit as cli_fit
    from hydrobench.cli import graph as cli_graph
    from hydrobench.cli import hil as cli_hil
    from hydrobench.cli import replay as cli_replay
    from hydrobench.cli import valves as cli_valves

    return [cli_graph.register, cli_data.register, cli_replay.register, cli_control.register,
            cli_valves.register, cli_hil.register, cli_fit.register]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hydrobench`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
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
