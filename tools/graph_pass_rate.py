"""Pass rate of the live-graph tests (those that take the ``ros_env`` fixture), no reruns.

Runs the live-graph tests N times in a row (each pass one pytest process, no reruns, no
cache) and reports per test how many passes it passed, the passes in which every test
passed, and the load average before each pass. ``--busy`` keeps one core busy meanwhile
with a child process spinning a loop (the load a fit on the other core makes).

    python tools/graph_pass_rate.py -n 10 [--busy] [-k EXPR] [--json out.json] [--keep DIR]
        [test files]

Each failure's text goes into the JSON; with ``--keep`` a failing pass's temporary files
(the kill matrix's logs and bags among them) stay in DIR/passN.

Exit status 0 when every pass passed. docs/robustness.md has the figures it gave.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

COLLECT = r'''
import sys
import pytest

class Live:
    def __init__(self):
        self.ids = []
    def pytest_collection_modifyitems(self, items):
        self.ids = [i.nodeid for i in items if 'ros_env' in getattr(i, 'fixturenames', ())]

live = Live()
code = pytest.main(['--collect-only', '-q', '-p', 'no:cacheprovider', *sys.argv[1:]],
                   plugins=[live])
print('\n'.join(['--ids--', *live.ids]))
'''


def live_tests(paths: list[str], keyword: str | None) -> list[str]:
    """Node ids of the collected tests that take ``ros_env``."""
    args = [*paths, *(['-k', keyword] if keyword else [])]
    done = subprocess.run([sys.executable, '-c', COLLECT, *args], cwd=REPO,
                          capture_output=True, text=True, check=False)
    lines = done.stdout.splitlines()
    if '--ids--' not in lines:
        raise SystemExit(f'collection failed:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}')
    return lines[lines.index('--ids--') + 1:]


def load_average() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def run_pass(ids: list[str], report: Path, basetemp: Path
             ) -> tuple[dict[str, str], dict[str, str]]:
    """One pytest pass over ``ids`` with its temporary files in ``basetemp``: outcome per
    node id ('passed', 'failed', 'skipped'), and each failure's text."""
    subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                    f'--junitxml={report}', f'--basetemp={basetemp}', *ids], cwd=REPO,
                   capture_output=True, text=True, check=False)
    outcomes: dict[str, str] = {}
    failures: dict[str, str] = {}
    for case in ET.parse(report).getroot().iter('testcase'):
        module = case.get('classname', '').replace('.', '/')
        nodeid = f"{module}.py::{case.get('name')}"
        bad = [child for child in case if child.tag in ('failure', 'error')]
        kinds = {child.tag for child in case}
        outcomes[nodeid] = ('failed' if bad else
                            'skipped' if 'skipped' in kinds else 'passed')
        if bad:
            failures[nodeid] = (bad[0].text or bad[0].get('message') or '')[-6000:]
    return outcomes, failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('paths', nargs='*', default=['test'], help='test files or dirs')
    parser.add_argument('-n', '--passes', type=int, default=10)
    parser.add_argument('-k', dest='keyword', help='only tests matching this expression')
    parser.add_argument('--busy', action='store_true', help='keep one core busy meanwhile')
    parser.add_argument('--json', type=Path, help='write the figures here')
    parser.add_argument('--keep', type=Path, help='keep the temporary files of each '
                        'failing pass (pytest --basetemp) in this folder')
    args = parser.parse_args(argv)

    ids = live_tests(args.paths, args.keyword)
    print(f'{len(ids)} live-graph tests, {args.passes} passes'
          + (', one core busy' if args.busy else ''), flush=True)
    busy = subprocess.Popen([sys.executable, '-c', 'while True: pass']) if args.busy else None
    results: dict[str, list[str]] = {i: [] for i in ids}
    passes = []
    try:
        with tempfile.TemporaryDirectory(prefix='graph-pass-') as tmp:
            for n in range(args.passes):
                load, started = load_average(), time.monotonic()
                basetemp = (args.keep or Path(tmp)) / f'pass{n + 1}'
                outcomes, failures = run_pass(ids, Path(tmp) / f'pass{n}.xml', basetemp)
                failed = sorted(i for i, o in outcomes.items() if o == 'failed')
                if not failed:
                    shutil.rmtree(basetemp, ignore_errors=True)
                for i in ids:
                    results.setdefault(i, []).append(outcomes.get(i, 'missing'))
                passes.append({'load_before': round(load, 2), 'failed': failed,
                               'seconds': round(time.monotonic() - started, 1),
                               'load_after': round(load_average(), 2),
                               'failures': failures})
                print(f'pass {n + 1}: load {load:.2f}, {len(failed)} failed, '
                      f'{passes[-1]["seconds"]:.0f} s' + ''.join(f'\n  {f}' for f in failed),
                      flush=True)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    clean = sum(1 for p in passes if not p['failed'])
    print(f'{clean} of {len(passes)} passes with every test passed')
    for nodeid, seen in results.items():
        bad = sum(1 for o in seen if o not in ('passed', 'skipped'))
        if bad:
            print(f'  {nodeid}: passed {len(seen) - bad} of {len(seen)}')
    if args.json is not None:
        args.json.write_text(json.dumps({'busy': args.busy, 'tests': len(ids),
                                         'passes': passes, 'per_test': results}, indent=1))
    return 0 if clean == len(passes) else 1


if __name__ == '__main__':
    sys.exit(main())
