"""Is the bag of a scenario byte-identical between a commit and the work tree?

``python tools/bag_identity.py BASE [SCENARIO]`` checks BASE out into a temporary git
worktree, runs ``hydrobench simulate SCENARIO`` there and here into bag directories of the
same name, and compares every file's SHA-256. Exit 0 when they are identical.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def simulate(source: Path, scenario: str, bag: Path) -> dict[str, str]:
    """Run ``hydrobench simulate`` from the tree ``source``; SHA-256 of each bag file."""
    env = {**os.environ, 'PYTHONPATH': str(source)}
    subprocess.run([sys.executable, '-m', 'hydrobench.cli', 'simulate', scenario, '-o',
                    str(bag), '--overwrite', '--quiet'], cwd=source, env=env, check=True)
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in sorted(bag.iterdir())}


def main(argv: list[str]) -> int:
    """Compare BASE's bag with the work tree's; print both digests."""
    base = argv[0] if argv else 'HEAD'
    scenario = argv[1] if len(argv) > 1 else 'config/scenarios/open_loop_step.yaml'
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / 'base'
        subprocess.run(['git', 'worktree', 'add', '--detach', str(tree), base], cwd=REPO,
                       check=True, capture_output=True)
        try:
            bag = Path(tmp) / 'bag' / 'run'
            before = simulate(tree, scenario, bag)
            after = simulate(REPO, scenario, bag)
        finally:
            subprocess.run(['git', 'worktree', 'remove', '--force', str(tree)], cwd=REPO,
                           check=False)
    for name in sorted(set(before) | set(after)):
        print(f'{name}: {base} {before.get(name, "-")}  work tree {after.get(name, "-")}')
    same = before == after
    print('identical' if same else 'DIFFERENT')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
