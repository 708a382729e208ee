"""Subcommands that start the ROS 2 node graph (``hydrobench run``, ``hydrobench node``)."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from pathlib import Path

from hydrobench.nodes import NODES


def register(sub: argparse._SubParsersAction) -> None:
    """Add the graph subcommands to the ``hydrobench`` parser."""
    run = sub.add_parser(
        'run', help='run a scenario through the ROS 2 node graph into an MCAP bag',
        description='Start plant, signal, controller (closed loop) and recorder as separate '
        'processes, run the scenario and leave the bag. DDS stays on this machine unless '
        'ROS_AUTOMATIC_DISCOVERY_RANGE is set.')
    run.add_argument('scenario', help='scenario YAML file')
    run.add_argument('-o', '--output', required=True, help='bag directory to write')
    mode = run.add_mutually_exclusive_group()
    mode.add_argument('--lockstep', dest='mode', action='store_const', const='lockstep',
                      help='plant owns /clock, every node on sim time; deterministic (default)')
    mode.add_argument('--realtime', dest='mode', action='store_const', const='realtime',
                      help='plant ticks on the wall clock')
    run.set_defaults(mode='lockstep')
    run.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    run.add_argument('--external-controller', action='store_true',
                     help='start no controller: one of your own closes the loop')
    run.add_argument('--composed', action='store_true',
                     help='lockstep: run every node in one process (one executor, one start-up, '
                     'no round trip between processes per tick); the log is DIR/graph.log')
    run.add_argument('--log-dir', help='write each node\'s output to DIR/<node>.log')
    run.add_argument('--timeout', type=float, help='give up after this many seconds')
    run.add_argument('--json', action='store_true', help='print a JSON summary')
    run.add_argument('--faults', help='YAML file with a faults: list to inject in the plant '
                     '(sensor noise/bias/quantization/delay/dropout/frozen, command delay, '
                     'stuck spool, supply drop, pump failure)')
    run.add_argument('--foxglove', nargs='?', type=int, const=8765, metavar='PORT',
                     help='serve the bench topics live to Foxglove on ws://HOST:PORT '
                     '(default port 8765; docs/live_view.md)')
    run.add_argument('--foxglove-host', default='127.0.0.1', metavar='HOST',
                     help='address the live view binds (default 127.0.0.1, this machine only; '
                     '0.0.0.0 opens it to the network)')
    run.add_argument('--foxglove-wait', action='store_true',
                     help='start the run only once a Foxglove client shows the joint state')
    run.set_defaults(func=cmd_run)

    node = sub.add_parser(
        'node', help='run one node in the foreground (like `ros2 run hydrobench <node>`)',
        description='Run one node; arguments after the name go to it, ROS arguments after '
        '--ros-args (e.g. -p clock_mode:=lockstep, --params-file FILE).')
    node.add_argument('name', choices=NODES, help='which node')
    node.add_argument('args', nargs=argparse.REMAINDER, help='node arguments and --ros-args')
    node.set_defaults(func=cmd_node)


def cmd_run(args: argparse.Namespace) -> int:
    """``hydrobench run``: the scenario through the node graph; Ctrl-C stops it cleanly."""
    from hydrobench.config.scenario import load_scenario
    from hydrobench.nodes.graph import run_graph

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    scenario = load_scenario(args.scenario)
    overrides = {}
    if args.faults:
        from hydrobench.hil.spec import faults_json, load_fault_file

        overrides = {'plant': {'faults': faults_json(load_fault_file(args.faults))}}
    if args.foxglove is not None:
        overrides.setdefault('plant', {}).update(
            foxglove_port=args.foxglove, foxglove_host=args.foxglove_host,
            foxglove_wait=args.foxglove_wait)
        print(f'live view: open ws://{args.foxglove_host}:{args.foxglove} in Foxglove '
              '(docs/live_view.md)', file=sys.stderr)
    result = run_graph(scenario, Path(args.output), args.mode, overwrite=args.overwrite,
                       external_controller=args.external_controller, log_dir=args.log_dir,
                       timeout=args.timeout, overrides=overrides, composed=args.composed)
    summary = {'scenario': scenario.file, 'bag': args.output, 'mode': args.mode,
               'wall_time_s': round(result.wall_time, 3), 'exit': result.returncodes,
               'interrupted': result.interrupted}
    for note in result.housekeeping + result.notes:
        print(f'hydrobench: {note}', file=sys.stderr)
    if args.json:
        summary['notes'] = result.notes
        print(json.dumps(summary))
    elif result.interrupted:
        print(f'interrupted; the bag {args.output} holds what was recorded', file=sys.stderr)
    else:
        print(f'wrote {args.output} ({scenario.duration:g} s of {scenario.name} in '
              f'{result.wall_time:.1f} s, {args.mode})')
    return 130 if result.interrupted else 0


def cmd_node(args: argparse.Namespace) -> int:
    """``hydrobench node NAME``: one node in the foreground."""
    module = importlib.import_module(f'hydrobench.nodes.{args.name}')
    return int(module.main(args.args))
