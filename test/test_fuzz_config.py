"""Generated bad bench and scenario files: each loads or fails with one line per issue that
names the file (no traceback, no other exception type, no hang).

The files are the shipped ones mutated line by line (lines deleted, duplicated, swapped,
re-indented, a value replaced by junk text) and key by key (a value replaced by a wrong type,
a negative, NaN, a huge number, units garbage, unicode; a key deleted or added), plus bytes
changed at random. The shipped files themselves must load. HYDROBENCH_FUZZ_EXAMPLES raises
the number of cases (tools/fuzz_inputs.py).
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from fuzz_support import (
    JUNK_TEXT,
    check_message,
    fuzz_settings,
    junk_values,
    moved_line,
    outcome,
    several_byte_mutations,
)
from hypothesis import example, given
from hypothesis import strategies as st

from hydrobench.config.bench import BENCH
from hydrobench.config.errors import ConfigError
from hydrobench.config.loader import load
from hydrobench.config.parameters import ParameterError, resolve
from hydrobench.config.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / 'config' / 'scenarios').glob('*.yaml'))
BENCH_TEXT = (ROOT / 'config' / 'bench.yaml').read_text(encoding='utf-8')

_WORK = Path(tempfile.mkdtemp(prefix='hb-fuzz-config-'))
atexit.register(shutil.rmtree, _WORK, True)  # one folder for all examples, gone at exit
shutil.copytree(ROOT / 'config', _WORK / 'config')
BENCH_FILE = _WORK / 'config' / 'fuzz_bench.yaml'
SCENARIO_FILE = _WORK / 'config' / 'scenarios' / 'fuzz_scenario.yaml'


# ---- mutations -----------------------------------------------------------------------------

def _paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys and indices) into a YAML tree, the root included."""
    found = [prefix]
    if isinstance(tree, dict):
        for key, value in tree.items():
            found += _paths(value, (*prefix, key))
    elif isinstance(tree, list):
        for i, value in enumerate(tree):
            found += _paths(value, (*prefix, i))
    return found


def _mutate_tree(tree: Any, path: tuple, op: str, value: Any) -> Any:
    """``tree`` with the node at ``path`` replaced, deleted, given a sibling, or wrapped."""
    if not path:
        return value if op == 'replace' else tree
    parent = tree
    for step in path[:-1]:
        parent = parent[step]
    last = path[-1]
    if op == 'replace':
        parent[last] = value
    elif op == 'delete':
        del parent[last]
    elif op == 'sibling' and isinstance(parent, dict):
        parent[str(value)[:20] or 'x'] = parent[last]
    elif op == 'sibling':
        parent.append(value)
    elif op == 'wrap':
        parent[last] = [parent[last]] if not isinstance(parent[last], list) else {
            'x': parent[last]}
    return tree


@st.composite
def tree_mutants(draw: st.DrawFn, text: str) -> str:
    """YAML text of ``text``'s tree with one to three keys or values made wrong."""
    tree = yaml.safe_load(text)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(tree)
        path = draw(st.sampled_from(paths[1:] or paths))
        op = draw(st.sampled_from(['replace', 'replace', 'replace', 'delete', 'sibling', 'wrap']))
        tree = _mutate_tree(tree, path, op, draw(junk_values()))
    return yaml.safe_dump(tree, allow_unicode=True, sort_keys=False)


@st.composite
def line_mutants(draw: st.DrawFn, text: str) -> str:
    """``text`` with one to four lines deleted, duplicated, swapped, re-indented or given a
    junk value after the colon."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        if not lines:
            break
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(['value', 'value', 'value', 'delete', 'dup', 'swap', 'indent']))
        if op == 'value':
            head = lines[i].split(':', 1)[0] if ':' in lines[i] else lines[i]
            junk = draw(st.one_of(st.sampled_from(JUNK_TEXT), st.text(max_size=12)))
            lines[i] = f'{head}: {junk}'
        elif not moved_line(draw, lines, i, op):
            lines[i] = ' ' * draw(st.integers(0, 6)) + lines[i].lstrip()
    return '\n'.join(lines) + '\n'


def file_mutants(text: str) -> st.SearchStrategy[bytes]:
    """Mutants of a YAML file: by line, by key, by byte."""
    data = text.encode()
    return st.one_of(line_mutants(text).map(str.encode), tree_mutants(text).map(str.encode),
                     several_byte_mutations(data))


# ---- the shipped files load --------------------------------------------------------------

def test_the_shipped_files_load() -> None:
    """The unmutated bases are valid and must load (else every case below is an error)."""
    BENCH_FILE.write_text(BENCH_TEXT, encoding='utf-8')
    assert load(BENCH_FILE, BENCH)['valve']['nominal_flow'] > 0
    for scenario in SCENARIOS:
        SCENARIO_FILE.write_bytes(scenario.read_bytes())
        assert load_scenario(SCENARIO_FILE).duration > 0, scenario.name


# ---- bench files -----------------------------------------------------------------------------

def _load_bench(data: bytes) -> Any:
    BENCH_FILE.write_bytes(data)
    return outcome(lambda: load(BENCH_FILE, BENCH), [str(BENCH_FILE)])


@fuzz_settings()
@given(file_mutants(BENCH_TEXT))
@example(b'valve:\n  nominal_flow: 1e400 l/min\n')
@example(b'valve:\n  nominal_flow: .nan\n')
@example(b'fluid:\n  density: [1, 2]\n')
@example(b'cylinder: 5\n')
@example(b'\xff\xfe')
@example(b'valve:\n  "nominal\\nflow": 40 l/min\n')  # a key with a newline: one line
def test_bench_file_mutants_load_or_name_the_file(data: bytes) -> None:
    _load_bench(data)


@fuzz_settings(100, share=0.1)
@given(st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_bench_files_from_scratch_load_or_name_the_file(data: bytes) -> None:
    _load_bench(data)


# ---- scenario files -----------------------------------------------------------------------

def _load_scenario(data: bytes) -> Any:
    SCENARIO_FILE.write_bytes(data)
    return outcome(lambda: load_scenario(SCENARIO_FILE),
                   [str(SCENARIO_FILE), str(_WORK / 'config')])


@st.composite
def scenario_mutants(draw: st.DrawFn) -> bytes:
    base = draw(st.sampled_from(SCENARIOS)).read_text(encoding='utf-8')
    return draw(file_mutants(base))


@fuzz_settings(120)
@given(scenario_mutants())
@example(b'bench: ../bench.yaml\ncircuit: open_loop\nduration: .inf s\n')
@example(b'bench: ../bench.yaml\nbench_overrides: {valve.tau: [1]}\n')
@example(b'bench: ../nowhere.yaml\n')
@example(b'bench: /bench.yaml\n')  # once an error naming only the missing file
@example(b'bench: 5\n')
@example(b'bench: ../bench.yaml\ncircuit: open_loop\nstimulus: {kind: [steps]}\n')  # TypeError
def test_scenario_file_mutants_load_or_name_the_file(data: bytes) -> None:
    result = _load_scenario(data)
    assert not isinstance(result, ConfigError) or result.issues


# ---- found by the generated cases ---------------------------------------------------------

SUPERSCRIPT_POINT = 'valve.edges.pb.flow_curve.flow.\u00b3'
"""A table point whose index is '3' as a superscript: str.isdigit() takes it, int() does not
(it was a ValueError traceback from the override layer, the parameter names and TwinCAT's
start stamp)."""


def test_a_table_index_that_is_no_decimal_number_is_one_error_naming_the_key() -> None:
    with pytest.raises(ConfigError) as err:
        load_scenario(ROOT / 'config' / 'scenarios' / 'valve_flow_curve.yaml',
                      overrides={SUPERSCRIPT_POINT: '5 l/min'})
    check_message(err.value, ['overrides'])
    assert 'valve.edges.pb.flow_curve.flow' in str(err.value)
    with pytest.raises(ParameterError) as err:
        resolve(SUPERSCRIPT_POINT)
    check_message(err.value, [SUPERSCRIPT_POINT])
    # a decimal digit of another script is a number: the point is set
    scenario = load_scenario(ROOT / 'config' / 'scenarios' / 'valve_flow_curve.yaml',
                             overrides={'valve.edges.pb.flow_curve.flow.\u0663': '7 l/min'})
    flow = scenario.bench['valve']['edges']['pb']['flow_curve']['flow']
    assert flow[3] == pytest.approx(7e-3 / 60, rel=1e-12)
