"""The graph's static files: launch file, interface document, node parameters."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from hydrobench.control.pid import PIDGains
from hydrobench.io.topics import TOPICS

REPO = Path(__file__).resolve().parents[1]
NODES = ('plant', 'signal', 'controller', 'recorder')


def _declared(node: str) -> set[str]:
    text = (REPO / 'hydrobench' / 'nodes' / f'{node}.py').read_text()
    names = set(re.findall(r"declare\(\s*self,\s*'(\w+)'", text))
    names.add('clock_mode')  # common.clock_mode
    if 'load_scenario_param' in text:
        names.add('scenario')
    if node == 'controller':
        names |= set(PIDGains.__dataclass_fields__)
    return names


def test_launch_file_parses() -> None:
    source = (REPO / 'launch' / 'bench.launch.py').read_text()
    tree = ast.parse(source)
    functions = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    assert 'launch_ros.actions' in source and 'hydrobench.graph' in source


def test_interface_lists_every_topic_type_and_executable() -> None:
    doc = (REPO / 'docs' / 'interface.md').read_text()
    for topic in TOPICS.values():
        row = next((line for line in doc.splitlines() if line.startswith(f'| `{topic.name}`')),
                   None)
        assert row is not None, topic.name
        assert f'`{topic.msgtype}`' in row, topic.name
    for node in NODES:
        assert f'| `{node}` |' in doc
    for word in ('reliable', 'volatile', 'depth 100', 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET',
                 'ROS_DOMAIN_ID', 'hydrobench run'):
        assert word in doc, word


def test_interface_lists_every_parameter() -> None:
    doc = (REPO / 'docs' / 'interface.md').read_text()
    sections = re.split(r'^### ', doc, flags=re.M)
    for node in NODES:
        section = next(s for s in sections if s.startswith(f'{node}\n'))
        documented = set(re.findall(r'^\| `(\w+)` \|', section, flags=re.M))
        assert _declared(node) == documented, node
