"""Run a HIL test file: per case the graph (plant, signal, recorder) plus the controller
under test, a bag, a verdict; then the reports.

The controller under test is any command (``--controller-cmd``); it is started with
``{python}``, ``{scenario}``, ``{mode}`` and ``{domain}`` replaced in its text and the same
values in HYDROBENCH_* environment variables, and must close the loop on the bench topics
(docs/interface.md). Without a command, hydrobench's own controller node is the one under
test. Every case ends within its time budget: a controller that crashes, hangs or never
publishes gives a failing verdict with its reason, not a hung harness.

With ``jobs`` > 1 the cases run in parallel, each graph (and controller under test) on a DDS
domain of its own, so they cannot see each other; lockstep verdicts equal a serial run's.
In lockstep each job runs its graphs in one persistent worker process (nodes/workers.py:
the imports of rclpy, the kernels and scipy once per job, not once per case), and a case is
judged and plotted in a thread of its own while the job's next case runs.

With ``dask`` (a scheduler's address) the cases are tasks on the cluster (``DaskCases``):
each graph runs in a worker's machine on a DDS domain no other case there holds, and the verdict
comes back; verdicts equal a serial run's too. A campaign (hil/campaign.py) is only more
cases: the runner adds its summary (report.md, campaign.csv, campaign.png).
"""

from __future__ import annotations

import fcntl
import os
import shlex
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

import numpy as np

from hydrobench.config.scenario import load_scenario
from hydrobench.hil.report import (
    CaseOutcome,
    plot_case,
    prepare_plots,
    write_campaign,
    write_junit,
    write_markdown,
)
from hydrobench.hil.spec import Case, TestFile, criterion_signals, faults_json
from hydrobench.hil.verdict import CaseRecord, evaluate
from hydrobench.io import BagError, read_series_many
from hydrobench.io import topics as T
from hydrobench.io.mapping import SIGNALS
from hydrobench.io.samples import joint_topic
from hydrobench.nodes.graph import Graph, GraphError, node_env
from hydrobench.nodes.workers import GraphWorker

OUR_CONTROLLER = "hydrobench's controller node"


def _controller_command(template: str, scenario_file: Path, mode: str,
                        domain: str) -> list[str]:
    text = template.format(python=shlex.quote(sys.executable),
                           scenario=shlex.quote(str(scenario_file)), mode=mode, domain=domain)
    return ["bash", "-c", text]


def _stop(proc: subprocess.Popen[bytes], grace: float = 5.0) -> None:
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=grace)
    except (subprocess.TimeoutExpired, ProcessLookupError):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def _record(bag: Path, actuator: str, output: str, stroke: float,
            problems: list[str], signals: list[str] | None = None) -> CaseRecord:
    """The case's record from its bag: the fixed criteria's series on the output's grid, and
    ``signals`` (those the generic signal criteria need) as recorded."""
    joint = joint_topic(actuator)
    field = "velocity" if output == "angular_velocity" else "position"
    requests = [(joint, field), (joint, "position"), (T.SETPOINT.name, None),
                (T.VALVE_COMMAND.name, None), (T.PRESSURE_A.name, None),
                (T.PRESSURE_B.name, None)]
    wanted = {s: (SIGNALS[s].topic_for(actuator), SIGNALS[s].field) for s in signals or []}
    try:
        series = read_series_many(bag, [*requests, *wanted.values()])
    except BagError as exc:
        if any(p.startswith("the controller never") for p in problems):
            pass
        elif T.VALVE_COMMAND.name in str(exc).split(" not in bag")[0]:
            # a graph connected to some command publisher that never sent one
            problems.append(f"the controller never published a valve command ({exc})")
        else:
            problems.append(f"no usable recording: {exc}")
        empty = np.zeros(0)
        return CaseRecord(empty, empty, empty, empty, empty, empty, empty, stroke,
                          problems=problems, actuator=actuator)
    t, y = series[requests[0]]
    n = len(t)

    def on_grid(key: tuple[str, str | None]) -> np.ndarray:
        ts, values = series[key]
        if len(ts) == 0:
            return np.full(n, np.nan)
        idx = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, len(ts) - 1)
        return values[idx]

    command = on_grid(requests[3])
    if np.all(np.isnan(command)) and not any("never" in p for p in problems):
        problems.append("the controller never published a valve command")
    return CaseRecord(time=t, setpoint=on_grid(requests[2]), output=y,
                      command=np.nan_to_num(command), p_a=on_grid(requests[4]),
                      p_b=on_grid(requests[5]), position=on_grid(requests[1]), stroke=stroke,
                      problems=problems, actuator=actuator,
                      signals={s: series[key][1] for s, key in wanted.items()})


def _read(log: Path | None) -> str:
    return log.read_text(errors="replace") if log is not None and log.exists() else ""


def _diagnostics_timeouts(log: Path | None) -> int:
    """Command timeouts the plant logged (watchdog trips and missing lockstep commands)."""
    if log is None or not log.exists():
        return 0
    text = log.read_text(errors="replace")
    return text.count("no valve command for") + text.count("lockstep: no command for tick")


@dataclass
class _Ran:
    """A case's graph has run: what judging it needs."""

    scenario: Any
    bag: Path
    plant_log: Path | None
    problems: list[str]
    wall_time: float


def run_case(test: TestFile, case: Case, out_dir: Path, controller: str | None,
             domain: int | None = None, composed: bool = True,
             worker: GraphWorker | None = None) -> CaseOutcome:
    """One case: graph + controller under test, bag, verdict (never hangs past the budget).

    ``domain``: the ROS_DOMAIN_ID of the case's graph and controller (default: this
    process's). ``composed``: in lockstep, the graph's nodes in one process (one start-up;
    the verdicts are those of separate processes), in ``worker`` if given (imported once
    for many cases).
    """
    return _judge(test, case, _run_graph(test, case, out_dir, controller, domain, composed,
                                         worker))


def _run_graph(test: TestFile, case: Case, out_dir: Path, controller: str | None,
               domain: int | None, composed: bool, worker: GraphWorker | None,
               loopback: bool = False) -> _Ran:
    scenario = load_scenario(case.scenario_file)
    case_dir = out_dir / case.name
    bag = case_dir / "bag"
    logs = case_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    external = controller is not None
    plant_params = {"startup_timeout": test.ready_timeout, "lockstep_timeout": 0.25,
                    "faults": faults_json(case.faults), "fault_seed": 1}
    env = dict(os.environ)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    if loopback:  # its domain is unique on this machine only: DDS must not leave it
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env.pop("ROS_STATIC_PEERS", None)
    graph = Graph(scenario, bag, test.mode, external_controller=external, overwrite=True,
                  log_dir=logs, env=env, overrides={"plant": plant_params},
                  composed=composed and test.mode == "lockstep",
                  worker=worker if composed and test.mode == "lockstep" else None)
    problems: list[str] = []
    started = time.monotonic()
    proc: subprocess.Popen[bytes] | None = None
    log_file: IO[bytes] | None = None
    try:
        graph.start()
        if external:
            log_file = (logs / "controller_under_test.log").open("wb")
            proc = subprocess.Popen(_controller_command(controller, case.scenario_file,
                                                        test.mode,
                                                        graph.env.get("ROS_DOMAIN_ID", "0")),
                                    env={**graph.env,
                                         "HYDROBENCH_SCENARIO": str(case.scenario_file),
                                         "HYDROBENCH_CLOCK_MODE": test.mode},
                                    stdin=subprocess.DEVNULL, stdout=log_file,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        deadline = started + case.budget
        plant = graph.procs["plant"]
        while plant.poll() is None:
            if proc is not None and proc.poll() is not None:
                # the case has failed: end it now rather than run out its ready timeout
                problems.append(f"the controller under test exited with code "
                                f"{proc.returncode} during the case")
                proc = None
                break
            if time.monotonic() > deadline:
                problems.append(f"the case did not end within its time budget of "
                                f"{case.budget:g} s (controller hung or never published?)")
                break
            time.sleep(0.05)
        if "graph not connected" in _read(graph.logs.get("plant")) and external:
            problems.append("the controller under test never published a valve command "
                            f"within the ready timeout of {test.ready_timeout:g} s")
        if not problems or plant.poll() is not None:
            try:
                graph.wait(timeout=max(5.0, deadline - time.monotonic()))
            except GraphError as exc:
                problems.append(str(exc).splitlines()[0])
        else:
            graph.stop()
    except GraphError as exc:
        problems.append(str(exc).splitlines()[0])
        graph.stop()
    finally:
        if proc is not None:
            _stop(proc)
        if log_file is not None:
            log_file.close()
        if any(p.poll() is None for p in graph.procs.values()):
            graph.stop()
        graph.close()
    return _Ran(scenario, bag, graph.logs.get("plant"), problems,
                time.monotonic() - started)


def _judge(test: TestFile, case: Case, ran: _Ran) -> CaseOutcome:
    """The verdict of a case whose graph has run: its recording against the criteria."""
    scenario, bag, problems = ran.scenario, ran.bag, ran.problems
    stroke = scenario.bench["cylinder"]["stroke"] if scenario.actuator == "cylinder" else np.inf
    record = _record(bag, scenario.actuator, test.output_kind, stroke, problems,
                     criterion_signals(case.criteria))
    record = CaseRecord(**{**record.__dict__, "command_timeouts": _diagnostics_timeouts(
        ran.plant_log)})
    unit = {"length": ("mm", 1e3), "angle": ("rad", 1.0),
            "angular_velocity": ("rpm", 60 / (2 * np.pi))}[test.output_kind]
    results = evaluate(record, case.criteria, unit, case.units)
    return CaseOutcome(case.name, results, record if len(record.time) >= 3 else None,
                       bag if bag.exists() else None, ran.wall_time)


def job_domains(jobs: int, base: int | None = None) -> list[int]:
    """The DDS domains of ``jobs`` parallel cases: ROS_DOMAIN_ID (``base``) and the ones
    after it, kept in 0..101 (ids above can collide with Linux's ephemeral ports)."""
    if base is None:
        base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return [(base + i) % 102 for i in range(jobs)]


def _wants_plot(test: TestFile, case: Case, outcome: CaseOutcome) -> bool:
    """A case's own PNG: every case, or in a campaign as its ``case_plots`` says."""
    if outcome.record is None:
        return False
    if test.campaign is None or not case.parameters:
        return True
    return {"all": True, "failed": not outcome.passed, "none": False}[test.campaign.case_plots]


def run_test_file(test: TestFile, out_dir: Path, controller: str | None,
                  progress: bool = True, jobs: int = 1,
                  domains: list[int] | None = None,
                  composed: bool = True,
                  workers: list[GraphWorker] | None = None,
                  dask: str | None = None,
                  campaign_plot: list[str] | None = None) -> list[CaseOutcome]:
    """Every case of the test file, then the Markdown and JUnit reports in ``out_dir`` (and
    a campaign's summary: a table in report.md, campaign.csv, campaign.png).

    ``jobs`` cases run at a time, each on one of ``domains`` (default ``job_domains``). In
    lockstep composed each job runs its graphs one after another in a persistent worker
    process (imported once): those of ``workers`` (started early by the caller; they are
    closed here), else new ones. A case's recording is judged and plotted while the job's
    next case runs. ``dask``: the cases run on the Dask cluster whose scheduler is at this
    address instead (see :class:`DaskCases`; ``out_dir`` must be a directory the workers
    see). ``campaign_plot``: the two keys of the campaign's pass/fail plot (default the
    test file's ``campaign.plot``, else the first two varied keys).
    """
    label, scale = {"length": ("position (mm)", 1e3), "angle": ("angle (rad)", 1.0),
                    "angular_velocity": ("speed (rad/s)", 1.0)}[test.output_kind]
    if dask:
        for unused in workers or []:
            unused.discard()
        outcomes = _on_dask(test, out_dir, controller, dask, domains, progress)
        prepare_plots()
        plots = {}
        for case, outcome in zip(test.cases, outcomes, strict=True):
            if _wants_plot(test, case, outcome):
                plot_case(outcome, out_dir / f"{outcome.name}.png", label, scale)
                plots[outcome.name] = f"{outcome.name}.png"
    else:
        outcomes, plots = _run_local(test, out_dir, controller, progress, jobs, domains,
                                     composed, workers or [], label, scale)
    suite = Path(test.file).stem
    summary = None
    if test.campaign is not None:
        keys = campaign_plot or test.campaign.plot
        summary = write_campaign(out_dir, test.campaign, test.cases, outcomes, keys)
    write_markdown(out_dir / "report.md", f"{suite} ({test.mode})", outcomes, plots,
                   controller or OUR_CONTROLLER, campaign=summary)
    write_junit(out_dir / "junit.xml", suite, outcomes)
    return outcomes


def _run_local(test: TestFile, out_dir: Path, controller: str | None, progress: bool,
               jobs: int, domains: list[int] | None, composed: bool,
               workers: list[GraphWorker], label: str, scale: float
               ) -> tuple[list[CaseOutcome], dict[str, str]]:
    """The cases in this machine's jobs: (outcomes in the file's order, their PNGs)."""
    total = len(test.cases)
    jobs = max(1, min(jobs, total))
    in_workers = composed and test.mode == "lockstep"
    for unused in workers[jobs if in_workers else 0:]:
        unused.discard()
    if in_workers:
        workers = workers[:jobs] + [GraphWorker(node_env()) for _ in range(jobs - len(workers))]
    plots: dict[str, str] = {}
    todo = iter(enumerate(test.cases, 1))
    taking = threading.Lock()
    judged: dict[int, Future[CaseOutcome]] = {}

    def judge(i: int, case: Case, ran: _Ran) -> CaseOutcome:
        outcome = _judge(test, case, ran)
        if progress:
            verdict = "PASS" if outcome.passed else "FAIL"
            print(f"[{i}/{total}] {case.name}: {verdict} ({outcome.wall_time:.1f} s)",
                  file=sys.stderr, flush=True)
        if _wants_plot(test, case, outcome):
            png = out_dir / f"{outcome.name}.png"
            plot_case(outcome, png, label, scale)
            plots[outcome.name] = png.name
        return outcome

    def job(domain: int | None, worker: GraphWorker | None) -> None:
        while True:
            with taking:
                i, case = next(todo, (0, None))
                if case is None:
                    return
            if progress:
                print(f"[{i}/{total}] {case.name} ...", file=sys.stderr, flush=True)
            ran = _run_graph(test, case, out_dir, controller, domain, composed, worker)
            judged[i] = judging.submit(judge, i, case, ran)  # while this job's next case runs

    job_ids = (domains or job_domains(jobs))[:jobs] if jobs > 1 else [None]
    try:
        with ThreadPoolExecutor(max_workers=1) as judging:
            judging.submit(prepare_plots)  # while the first graphs start
            with ThreadPoolExecutor(max_workers=jobs) as pool:
                ran_all = [pool.submit(job, domain, workers[n] if in_workers else None)
                           for n, domain in enumerate(job_ids)]
                for f in ran_all:
                    f.result()
            outcomes = [judged[i].result() for i in sorted(judged)]
    finally:
        for worker in workers:
            worker.close()
    return outcomes, {o.name: plots[o.name] for o in outcomes if o.name in plots}


DOMAIN_LOCKS = Path(tempfile.gettempdir()) / "hydrobench-domains"
"""Lock files of the DDS domains Dask-run cases hold on this machine, one per domain."""


@contextmanager
def domain_lock(candidates: list[int], poll: float = 0.2) -> Iterator[int]:
    """A DDS domain of ``candidates`` no other case on this machine holds (an exclusive
    ``flock`` on its file in DOMAIN_LOCKS) for the ``with`` block; waits while all are held.
    The lock goes with the process, so a killed worker frees its domain."""
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    while True:
        for domain in candidates:
            handle = (DOMAIN_LOCKS / f"{domain}.lock").open("w")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            try:
                yield domain
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)
                handle.close()
            return
        time.sleep(poll)


_THREAD_WORKERS: dict[int, GraphWorker] = {}
"""In a Dask worker: the persistent graph worker of each of its threads (imported once)."""


def _thread_worker() -> GraphWorker:
    worker = _THREAD_WORKERS.get(threading.get_ident())
    if worker is None:
        worker = _THREAD_WORKERS[threading.get_ident()] = GraphWorker(node_env())
    return worker


@dataclass(frozen=True)
class DaskCases:
    """A few cases as one Dask task: their graphs and the controller under test run in the
    Dask worker's machine one after another, each on a DDS domain of ``domains`` no other
    case there holds (:func:`domain_lock`), in lockstep composed in the worker thread's
    persistent graph process; a case is judged (its bag read) in a thread while the next
    one runs, as a local job does. The verdicts (with their records) come back. DDS stays on
    the machine's loopback, which is enough: a case's graph runs wholly in one worker."""

    test: TestFile
    out_dir: Path
    controller: str | None
    domains: list[int]

    def __call__(self, cases: list[Case]) -> list[CaseOutcome]:
        """Run and judge ``cases``, in order."""
        lockstep = self.test.mode == "lockstep"
        with ThreadPoolExecutor(max_workers=1) as judging:
            judged = []
            for case in cases:
                with domain_lock(self.domains) as domain:
                    ran = _run_graph(self.test, case, self.out_dir, self.controller, domain,
                                     lockstep, _thread_worker() if lockstep else None,
                                     loopback=True)
                judged.append(judging.submit(_judge, self.test, case, ran))
            return [f.result() for f in judged]


def dask_chunks(cases: list[Case]) -> list[list[Case]]:
    """The cases in tasks of up to 8 (a sixteenth of them): few enough tasks that a case's
    judging overlaps the next graph, enough that the workers share the work evenly."""
    size = max(1, min(8, len(cases) // 16))
    return [cases[i:i + size] for i in range(0, len(cases), size)]


def _on_dask(test: TestFile, out_dir: Path, controller: str | None, address: str,
             domains: list[int] | None, progress: bool) -> list[CaseOutcome]:
    """The outcomes of the cases run on the Dask cluster at ``address``, in file order."""
    from hydrobench.analysis.parallel import Workers, evaluate_many

    total = len(test.cases)
    # absolute paths: a worker's working directory is its own
    chunks = dask_chunks([replace(c, scenario_file=c.scenario_file.resolve())
                          for c in test.cases])
    sizes = [len(c) for c in chunks]

    def report(done: int, _total: int) -> None:
        print(f"[{sum(sizes[:done])}/{total}] cases done on {address}", file=sys.stderr,
              flush=True)

    task = DaskCases(test, out_dir.resolve(), controller, domains or job_domains(16))
    results = evaluate_many(task, chunks, Workers(dask=address), report if progress else None)
    return [outcome for chunk in results for outcome in chunk]
