"""Reports of a HIL run: Markdown with PNG plots for people, JUnit XML for CI systems."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrobench.hil.verdict import CaseRecord, Result, passed


@dataclass(frozen=True)
class CaseOutcome:
    """A finished case: its results, record, bag and wall time."""

    name: str
    results: list[Result]
    record: CaseRecord | None
    bag: Path | None
    wall_time: float

    @property
    def passed(self) -> bool:
        """True when every criterion passed."""
        return passed(self.results)


def prepare_plots() -> None:
    """Import what ``plot_case`` draws with (about 0.7 s), e.g. while the first cases run."""
    from matplotlib.backends import backend_agg  # noqa: F401
    from matplotlib.figure import Figure  # noqa: F401


def plot_case(outcome: CaseOutcome, path: Path, output_label: str, scale: float) -> None:
    """Setpoint and output, valve command and chamber pressures of one case.

    Drawn on a Figure of its own (no pyplot state), so parallel cases plot in their threads.
    """
    from matplotlib.figure import Figure

    rec = outcome.record
    assert rec is not None
    fig = Figure(figsize=(8, 7))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(rec.time, rec.setpoint * scale, "k--", label="setpoint")
    axes[0].plot(rec.time, rec.output * scale, label="output")
    axes[0].set_ylabel(output_label)
    axes[0].legend(loc="upper right")
    axes[1].plot(rec.time, rec.command, color="tab:red")
    axes[1].set_ylabel("valve command (V)")
    axes[2].plot(rec.time, (rec.p_a - rec.p_atm) / 1e5, label="p_A")
    axes[2].plot(rec.time, (rec.p_b - rec.p_atm) / 1e5, label="p_B")
    axes[2].set_ylabel("pressure (bar gauge)")
    axes[2].legend(loc="upper right")
    axes[2].set_xlabel("time (s)")
    verdict = "PASS" if outcome.passed else "FAIL"
    axes[0].set_title(f"{outcome.name}: {verdict}")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    # a fixed layout and legend place: tight_layout and loc="best" doubled the drawing time
    fig.subplots_adjust(left=0.1, right=0.97, top=0.95, bottom=0.07, hspace=0.12)
    fig.savefig(path, dpi=100)


def write_markdown(path: Path, title: str, outcomes: list[CaseOutcome], plots: dict[str, str],
                   controller: str) -> None:
    """The human report: a summary table, then each case's criteria and plot."""
    total = len(outcomes)
    failed = sum(not o.passed for o in outcomes)
    lines = [f"# HIL report: {title}", "", f"Controller under test: `{controller}`", "",
             f"**{total - failed} of {total} cases passed.**", "",
             "| case | verdict | wall time (s) |", "|---|---|---|"]
    lines += [f"| {o.name} | {'PASS' if o.passed else 'FAIL'} | {o.wall_time:.1f} |"
              for o in outcomes]
    for o in outcomes:
        lines += ["", f"## {o.name}: {'PASS' if o.passed else 'FAIL'}", "",
                  "| criterion | verdict | why |", "|---|---|---|"]
        lines += [f"| {r.name} | {'pass' if r.passed else 'FAIL'} | {r.reason} |"
                  for r in o.results]
        if o.bag is not None:
            lines += ["", f"Bag: `{o.bag}`"]
        if o.name in plots:
            lines += ["", f"![{o.name}]({plots[o.name]})"]
    path.write_text("\n".join(lines) + "\n")


def write_junit(path: Path, suite: str, outcomes: list[CaseOutcome]) -> None:
    """JUnit XML (testsuites/testsuite/testcase/failure) as CI systems read it."""
    root = ET.Element("testsuites", name="hydrobench-hil")
    failures = sum(not o.passed for o in outcomes)
    total_time = float(np.sum([o.wall_time for o in outcomes])) if outcomes else 0.0
    node = ET.SubElement(root, "testsuite", name=suite, tests=str(len(outcomes)),
                         failures=str(failures), errors="0", skipped="0",
                         time=f"{total_time:.3f}")
    for o in outcomes:
        case = ET.SubElement(node, "testcase", classname=f"hil.{suite}", name=o.name,
                             time=f"{o.wall_time:.3f}")
        bad = [r for r in o.results if not r.passed]
        if bad:
            failure = ET.SubElement(case, "failure", message="; ".join(r.reason for r in bad),
                                    type="CriterionFailed")
            failure.text = "\n".join(f"{r.name}: {r.reason}" for r in o.results)
        else:
            out = ET.SubElement(case, "system-out")
            out.text = "\n".join(f"{r.name}: {r.reason}" for r in o.results)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
