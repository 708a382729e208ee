"""Run every benchmark in turn (``make bench``): each prints its own output, then one table
of every benchmark's headline figures (see benchmarks/summary.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import summary  # noqa: E402


def main() -> int:
    """Run benchmarks/bench_*.py with this interpreter; non-zero if any fails."""
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        rows_file = Path(tmp) / 'rows.jsonl'
        env = {**os.environ, 'HYDROBENCH_BENCH_SUMMARY': str(rows_file)}
        for script in sorted(HERE.glob('bench_*.py')):
            print(f'== {script.name}', flush=True)
            failed |= subprocess.call([sys.executable, str(script)], env=env)
        rows = [json.loads(line) for line in rows_file.read_text().splitlines()
                ] if rows_file.exists() else []
    print('\n== all figures\n' + summary.table(rows))
    return failed


if __name__ == '__main__':
    sys.exit(main())
