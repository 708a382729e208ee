"""One table for ``make bench``: each benchmark adds its headline figures here.

A benchmark calls :func:`add` for each figure; when run by ``benchmarks/run_all.py`` the
rows go to the file named by ``HYDROBENCH_BENCH_SUMMARY`` (JSON lines) and run_all prints
them all as one table at the end. Run alone, a benchmark prints its own output only.
"""

from __future__ import annotations

import json
import os
from typing import Any


def add(benchmark: str, figure: str, value: float, unit: str, *, baseline: str = '',
        ratio: float | None = None, target: str = '') -> None:
    """Record one figure: its value and unit, the same-process baseline it is compared
    with, the ratio to it, and the target it must meet (text, e.g. '<= 0.4 s')."""
    path = os.environ.get('HYDROBENCH_BENCH_SUMMARY')
    if not path:
        return
    row: dict[str, Any] = {'benchmark': benchmark, 'figure': figure, 'value': value,
                           'unit': unit, 'baseline': baseline, 'ratio': ratio,
                           'target': target}
    with open(path, 'a', encoding='utf-8') as out:
        out.write(json.dumps(row) + '\n')


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ['| benchmark | figure | value | baseline (same run) | ratio | target |',
             '|---|---|---|---|---|---|']
    for r in rows:
        ratio = '' if r['ratio'] is None else f"{r['ratio']:.3g}"
        lines.append(f"| {r['benchmark']} | {r['figure']} | {r['value']:.4g} {r['unit']} | "
                     f"{r['baseline']} | {ratio} | {r['target']} |")
    return '\n'.join(lines)
