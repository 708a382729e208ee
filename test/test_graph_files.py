"""The graph's static files: launch file, interface document, node parameters."""

from __future__ import annotations

import ast
import importlib.util
import re
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from hydrobench.control.pid import PIDGains
from hydrobench.io.topics import TOPICS

REPO = Path(__file__).resolve().parents[1]
NODES = ('plant', 'signal', 'controller', 'recorder')


def _declared(node: str) -> set[str]:
    text = (REPO / 'hydrobench' / 'nodes' / f'{node}.py').read_text()
    if node == 'plant':  # the live view's parameters are the plant's, declared beside it
        text += (REPO / 'hydrobench' / 'nodes' / 'foxglove_view.py').read_text()
    names = set(re.findall(r"declare\(\s*(?:self|node),\s*'(\w+)'", text))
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
    assert 'launch_ros.actions' in source and 'hydrobench.nodes.graph' in source


class _Recorded:
    """Stands in for a launch action: keeps its arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


def _fake_launch(monkeypatch: pytest.MonkeyPatch, values: dict[str, str]) -> None:
    """Minimal `launch` and `launch_ros` modules (not on PyPI): actions record their
    arguments, LaunchConfiguration.perform returns ``values``."""

    class LaunchConfiguration:
        def __init__(self, name: str) -> None:
            self.name = name

        def perform(self, context: object) -> str:
            return values[self.name]

    names = {
        'launch': {'LaunchContext': object, 'LaunchDescription': _Recorded},
        'launch.actions': {n: type(n, (_Recorded,), {}) for n in (
            'DeclareLaunchArgument', 'EmitEvent', 'OpaqueFunction', 'RegisterEventHandler')},
        'launch.event_handlers': {'OnProcessExit': type('OnProcessExit', (_Recorded,), {})},
        'launch.events': {'Shutdown': type('Shutdown', (_Recorded,), {})},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': type('Node', (_Recorded,), {})},
    }
    for module_name, members in names.items():
        module = types.ModuleType(module_name)
        for key, value in members.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, module_name, module)


@pytest.mark.parametrize(('mode', 'external'), [('lockstep', 'false'), ('realtime', 'true')])
def test_launch_file_starts_what_hydrobench_run_starts(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, mode: str, external: str
) -> None:
    """Run under stand-ins for launch/launch_ros: the nodes, their order and parameters
    are hydrobench.nodes.graph.plan's for the same scenario (what `hydrobench run` starts), and
    the launch shuts down when the plant exits."""
    from hydrobench.config.scenario import load_scenario
    from hydrobench.nodes.graph import plan

    scenario = REPO / 'config' / 'scenarios' / 'position_servo.yaml'
    values = {'scenario': str(scenario), 'output': str(tmp_path / 'bag'), 'mode': mode,
              'external_controller': external, 'record': 'true'}
    _fake_launch(monkeypatch, values)
    import ament_index_python.packages as packages

    monkeypatch.setattr(packages, 'get_package_share_directory', lambda name: str(REPO))
    spec = importlib.util.spec_from_file_location('bench_launch', REPO / 'launch' /
                                                  'bench.launch.py')
    launch_file = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(launch_file)
    description = launch_file.generate_launch_description()
    (entities,) = description.args
    declared = {a.args[0]: a.kwargs['default_value'] for a in entities[:-1]}
    assert declared['scenario'] == str(REPO / 'config' / 'scenarios' / 'open_loop_step.yaml')
    actions = entities[-1].kwargs['function'](object())
    nodes, (handler,) = actions[:-1], actions[-1:]
    expected = plan(load_scenario(scenario), tmp_path / 'bag', mode,
                    external_controller=external == 'true')
    assert [n.kwargs['name'] for n in nodes] == [
        name for name in ('recorder', 'controller', 'signal', 'plant') if name in expected]
    assert ('controller' in expected) == (external == 'false')
    for node in nodes:
        name = node.kwargs['name']
        assert node.kwargs['package'] == 'hydrobench' and node.kwargs['executable'] == name
        assert node.kwargs['parameters'] == [expected[name]]
    on_exit = handler.args[0]
    assert on_exit.kwargs['target_action'] is nodes[-1]
    assert type(on_exit.kwargs['on_exit'][0].kwargs['event']).__name__ == 'Shutdown'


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


def test_nodes_default_to_localhost_discovery_unless_set(monkeypatch: pytest.MonkeyPatch) -> None:
    from hydrobench.nodes.graph import node_env

    monkeypatch.delenv('ROS_AUTOMATIC_DISCOVERY_RANGE', raising=False)
    assert node_env()['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')  # two machines
    assert node_env()['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert str(REPO) in node_env()['PYTHONPATH'].split(':')
