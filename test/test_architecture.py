"""The layout's contracts: import-linter's layers and forbidden imports, no cycles, files
of one purpose, a package root of the public API only, a dependency picture that matches
the code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import grimp
import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'hydrobench'
sys.path.insert(0, str(REPO / 'tools'))

import dependency_graph  # noqa: E402


def test_import_contracts_are_kept() -> None:
    lint = Path(sys.executable).with_name('lint-imports')
    done = subprocess.run([str(lint), '--no-cache'], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'BROKEN' not in done.stdout
    assert 'Contracts: ' in done.stdout and ' broken' in done.stdout
    assert done.stdout.count('KEPT') >= 5


def test_contracts_cover_every_layer() -> None:
    import tomllib

    config = tomllib.loads((REPO / 'pyproject.toml').read_text())['tool']['importlinter']
    layers = next(c for c in config['contracts'] if c['type'] == 'layers')['layers']
    named = {part.strip().removeprefix('hydrobench.') for layer in layers
             for part in layer.split('|')}
    packages = {p.name for p in PACKAGE.iterdir() if (p / '__init__.py').is_file()}
    assert packages == named


def test_package_root_holds_only_the_public_api() -> None:
    modules = {p.name for p in PACKAGE.glob('*.py')}
    assert modules == {'__init__.py', '__main__.py'}


def test_no_module_over_700_lines() -> None:
    long = {str(p.relative_to(REPO)): n for p in PACKAGE.rglob('*.py')
            if (n := len(p.read_text(encoding='utf-8').splitlines())) > 700}
    assert not long


def _cycles(adjacency: dict[str, list[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in adjacency:
        if root in index:
            continue
        work = [(root, iter(adjacency[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(adjacency[child])))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({'a': ['b'], 'b': ['c'], 'c': ['a'], 'd': ['a']}) == [['a', 'b', 'c']]
    assert _cycles({'a': ['b'], 'b': []}) == []


def test_no_import_cycles() -> None:
    graph = grimp.build_graph('hydrobench', exclude_type_checking_imports=True)
    adjacency = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    assert _cycles(adjacency) == []


def test_dependency_picture_matches_the_code() -> None:
    text = dependency_graph.DOC.read_text(encoding='utf-8')
    expected = dependency_graph.render_document(
        text, dependency_graph.mermaid(dependency_graph.package_edges()))
    assert text == expected, 'docs/architecture.md is stale: run `make architecture`'


@pytest.mark.parametrize('layer', ['model', 'solver'])
def test_physics_core_imports_nothing_of_hydrobench_outside_itself(layer: str) -> None:
    edges = dependency_graph.package_edges()
    allowed = {'model'} if layer == 'solver' else set()
    assert edges[layer] <= allowed
