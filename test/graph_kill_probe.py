"""Kill-matrix probe (test/test_graph_kill_matrix.py): runs each case of a JSON list of
cases as ``hydrobench run`` would, one after the other in this one launcher process
(it forks the node processes, nodes/forked.py), and prints one JSON line per case.

A case is ``{"id", "mode", "victim", "phase", "signal"}``: mode 'realtime', 'lockstep' or
'composed'; victim a node ('plant', 'signal', 'controller', 'recorder'), 'graph' (the
composed process), 'external' (a foreign controller, test/foreign_controller.py) or 'run'
(the launcher itself, sent ``signal``); phase 'startup' (right after the victim started,
before tick 0), 'mid' (ticking) or 'shutdown' (after the plant's last tick). Node victims
get SIGKILL. A watcher process (WATCHER) strikes once the plant's log shows the phase;
the launcher's own wait goes on meanwhile, as in a user's run.

Usage: ``python graph_kill_probe.py CASES.json OUT_DIR LONG.yaml SHORT.yaml``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from test_graph_support import stop_foreign

from hydrobench.config.scenario import load_scenario
from hydrobench.nodes.graph import Graph, GraphError, node_env, run_graph

FOREIGN = Path(__file__).with_name('foreign_controller.py')
MID_AFTER_S = {'realtime': 0.5, 'lockstep': 0.5, 'composed': 0.5}
"""'mid': this long after tick 0 (a loaded lockstep plant killed 0.1 s after tick 0 had at
times sent the recorder nothing yet: it sends its ticks in batches)."""


WATCHER = r"""
import json, os, signal, sys, time
case, log, pids = json.loads(sys.argv[1]), sys.argv[2], sys.argv[3]
delay = float(sys.argv[4])
tick0_at = None
while True:
    time.sleep(0.005)
    text = open(log, errors='replace').read() if os.path.exists(log) else ''
    ticking = 'graph connected: tick 0' in text
    if ticking and tick0_at is None:
        tick0_at = time.monotonic()
    if not os.path.exists(pids) or (case['victim'] == 'run' and not os.path.exists(log)):
        continue
    if case['phase'] == 'mid' and (tick0_at is None or time.monotonic() - tick0_at < delay):
        continue
    if case['phase'] == 'shutdown' and 'scenario done at tick' not in text:
        continue
    pid = json.load(open(pids))['pid']
    try:
        os.kill(pid, getattr(signal, case.get('signal') or 'SIGKILL'))
        alive = True
    except ProcessLookupError:
        alive = False
    print(json.dumps({'alive': alive, 'after_tick0': ticking, 'at': time.monotonic()}))
    break
"""
"""A process of its own that strikes once the case's phase is reached: it watches the
plant's log and sends the signal to the pid the probe wrote (a signal handler in the
launcher would run in its forked children too)."""


def _write_pid(path: Path, pid: int) -> None:
    """Write the victim's pid for the watcher at once (a rename): the watcher polls for the
    file and reads it when it appears, so it must never see it empty or half written."""
    part = path.with_suffix('.part')
    part.write_text(json.dumps({'pid': pid}))
    os.replace(part, path)


def _watch(case: dict[str, Any], log: Path, pids: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, '-c', WATCHER, json.dumps(case), str(log),
                             str(pids), str(MID_AFTER_S[case['mode']])],
                            stdout=subprocess.PIPE, text=True)


def run_case(case: dict[str, Any], out: Path, long: Path, short: Path) -> dict[str, Any]:
    """One run of the matrix; what it ended with."""
    mode, victim, phase = case['mode'], case['victim'], case['phase']
    composed = mode == 'composed'
    graph_mode = 'lockstep' if composed else mode
    external = victim == 'external'
    scenario = load_scenario(short if external or phase == 'shutdown' else long)
    case_dir = out / case['id']
    bag, logs = case_dir / 'bag', case_dir / 'logs'
    logs.mkdir(parents=True)
    plant_log = logs / ('graph.log' if composed else 'plant.log')
    kwargs: dict[str, Any] = {'log_dir': logs, 'composed': composed,
                              'external_controller': external}
    if external:  # a controller killed before its publisher exists: start without it soon
        kwargs['overrides'] = {'plant': {'startup_timeout': 3.0}}
    foreign = None
    if external:
        env = node_env()
        env.pop('PYTHONPATH', None)
        foreign = subprocess.Popen([sys.executable, str(FOREIGN), '200'], env=env,
                                   stdout=(case_dir / 'foreign.log').open('wb'),
                                   stderr=subprocess.STDOUT)
    result: dict[str, Any] = {'id': case['id']}
    pids = case_dir / 'victim.json'
    watcher = _watch(case, plant_log, pids)
    started = time.monotonic()
    try:
        if victim == 'run':
            _write_pid(pids, os.getpid())
            # fork as `hydrobench run` does (this launcher imported rclpy, never ran it)
            ran = run_graph(scenario, bag, graph_mode, timeout=90, fork=True, **kwargs)
            result.update(outcome='interrupted' if ran.interrupted else 'ok',
                          codes=ran.returncodes, notes=ran.notes)
        else:
            graph = Graph(scenario, bag, graph_mode, fork=True, **kwargs)
            name = 'plant' if victim == 'graph' else victim
            try:
                graph.start()
                pid = foreign.pid if foreign is not None else graph.procs[name].pid
                _write_pid(pids, pid)
                ran = graph.wait(90)
                result.update(outcome='ok', codes=ran.returncodes, notes=ran.notes)
            except GraphError as exc:
                result.update(outcome='error', message=str(exc).splitlines()[0],
                              notes=graph.notes,
                              codes={n: p.returncode for n, p in graph.procs.items()})
            finally:
                graph.close()
    finally:
        ended = time.monotonic()
        if foreign is not None:
            stop_foreign(foreign)
        if watcher.poll() is None:  # the phase never came
            watcher.kill()
        out_text = watcher.communicate()[0]
    struck = json.loads(out_text) if out_text.strip() else None
    if struck is not None:  # from the strike to the run's end, s
        result['stop_s'] = round(ended - struck.pop('at'), 3)
    result.update(struck=struck, wall_s=round(ended - started, 2),
                  plant_log=plant_log.read_text(errors='replace') if plant_log.exists() else '')
    return result


def main() -> int:
    cases = json.loads(Path(sys.argv[1]).read_text())
    out, long, short = Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4])
    for case in cases:
        print(json.dumps(run_case(case, out, long, short)), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
