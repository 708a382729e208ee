"""The shipped Foxglove and PlotJuggler layouts name only topics and fields a bag has.

Every plotted series of config/layouts/ is resolved in a bag from ``hydrobench simulate``
(read with rosbags): its topic must be there and its field path must reach a number of
the topic's first message. /diagnostics comes from the plant node only (no offline bag has
it); what the layouts name of it is checked against a live run in test_foxglove_live.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from test_graph_support import OPEN_LOOP, write_scenario

from hydrobench.nodes.graph import node_env

LAYOUTS = Path(__file__).resolve().parents[1] / 'config' / 'layouts'
FOXGLOVE = LAYOUTS / 'hydrobench.foxglove.json'
PLOTJUGGLER = LAYOUTS / 'hydrobench.plotjuggler.xml'
DIAGNOSTICS = '/diagnostics'


def foxglove_paths(layout: dict) -> list[tuple[str, list[str]]]:
    """(topic, field path) of every Plot series; modifiers (``.@div(...)``) left out."""
    found = []
    for key, config in layout['configById'].items():
        if not key.startswith('Plot!'):
            continue
        for series in config['paths']:
            topic, _, rest = series['value'].partition('.')
            fields = [f for f in re.split(r'\.(?![^(]*\))', rest) if not f.startswith('@')]
            found.append((topic, fields))
    return found


def foxglove_diagnostics(layout: dict) -> list[tuple[str, str, str | None]]:
    """(hardware id, status name, key) that the diagnostics panels select."""
    found = []
    for key, config in layout['configById'].items():
        if key.startswith('Diagnostic'):
            assert config['topicToRender'] == DIAGNOSTICS, key
            if 'selectedName' in config:
                found.append((config['selectedHardwareId'], config['selectedName'], None))
    return found


def plotjuggler_series(root: ET.Element) -> list[str]:
    """Every series a curve plots, custom series replaced by their source series."""
    snippets = {s.get('name'): s for s in root.iter('snippet')}
    names = []
    for curve in root.iter('curve'):
        name = curve.get('name')
        if name in snippets:
            snippet = snippets[name]
            names.append(snippet.findtext('linked_source'))
            names += [s.text for s in snippet.findall('additional_sources/*')]
        else:
            names.append(name)
    return names


def plotjuggler_diagnostics(root: ET.Element) -> list[tuple[str, str, str]]:
    """(hardware id, status name, key) of the /diagnostics series PlotJuggler names
    ``/diagnostics/<hardware_id>/<name>/<key>``."""
    return [tuple(name[len(DIAGNOSTICS) + 1:].split('/'))
            for name in plotjuggler_series(root) if name.startswith(DIAGNOSTICS + '/')]


def diagnostics_references() -> list[tuple[str, str, str | None]]:
    """What both layouts name of the plant's /diagnostics (for the live test)."""
    return (foxglove_diagnostics(json.loads(FOXGLOVE.read_text()))
            + plotjuggler_diagnostics(ET.parse(PLOTJUGGLER).getroot()))


def resolve(msg: object, fields: list[str]) -> object:
    """Follow ``fields`` (``name`` or ``name[i]``) from ``msg``; KeyError if one is missing."""
    value = msg
    for part in fields:
        name, _, index = part.partition('[')
        if not hasattr(value, name):
            raise KeyError(f'{type(value).__name__} has no field {name!r}')
        value = getattr(value, name)
        if index:
            value = value[int(index.rstrip(']'))]
    return value


@pytest.fixture(scope='module')
def first_messages(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The first message of each topic of a ``hydrobench simulate`` bag, decoded."""
    from rosbags.highlevel import AnyReader

    tmp = tmp_path_factory.mktemp('layouts')
    scenario = write_scenario(tmp, OPEN_LOOP, 0.05, 'open_loop_step')
    bag = tmp / 'bag'
    proc = subprocess.run([sys.executable, '-m', 'hydrobench.cli.main', 'simulate',
                           str(scenario), '-o', str(bag), '--quiet'],
                          capture_output=True, text=True, env=node_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    first: dict[str, object] = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic not in first:
                first[conn.topic] = reader.deserialize(raw, conn.msgtype)
    return first


def test_foxglove_layout_names_what_the_bag_has(first_messages: dict[str, object]) -> None:
    layout = json.loads(FOXGLOVE.read_text())
    paths = foxglove_paths(layout)
    topics = {topic for topic, _ in paths}
    assert {'/bench/pressure/a', '/bench/pressure/b', '/bench/cylinder/joint_state',
            '/bench/valve/command', '/bench/valve/spool', '/bench/flow/a'} <= topics
    for topic, fields in paths:
        assert topic in first_messages, topic
        assert isinstance(resolve(first_messages[topic], fields), float), (topic, fields)
    assert foxglove_diagnostics(layout) == [('hydrobench', 'hydrobench: plant', None)]
    # every panel in the layout tree is configured, every configured panel is shown
    shown = re.findall(r'"([A-Za-z]+![A-Za-z0-9]+)"', json.dumps(layout['layout']))
    assert sorted(shown) == sorted(layout['configById'])


def test_foxglove_layout_units() -> None:
    layout = json.loads(FOXGLOVE.read_text())
    values = {s['label']: s['value'] for c in layout['configById'].values()
              for s in c.get('paths', [])}
    # bar gauge from absolute Pa, mm from m, l/min from m^3/s (1 m^3/s = 60 000 l/min)
    assert values['pA'].endswith('.@sub(101325).@div(100000)')
    assert values['x'].endswith('.@mul(1000)')
    assert values['qA'].endswith('.@mul(60000)')


def test_plotjuggler_layout_names_what_the_bag_has(first_messages: dict[str, object]) -> None:
    root = ET.parse(PLOTJUGGLER).getroot()
    topics = sorted(first_messages, key=len, reverse=True)
    series = [s for s in plotjuggler_series(root) if not s.startswith(DIAGNOSTICS + '/')]
    assert len(series) >= 10
    for name in series:
        topic = next((t for t in topics if name.startswith(t + '/')), None)
        assert topic is not None, f'{name}: no topic of the bag'
        fields = name[len(topic) + 1:].split('/')
        msg = first_messages[topic]
        if type(msg).__name__ == 'sensor_msgs__msg__JointState':
            # PlotJuggler names a joint state's series <topic>/<joint>/<position|...>
            joint, field = fields
            value = getattr(msg, field)[list(msg.name).index(joint)]
        else:
            value = resolve(msg, [f.replace('.', '[') + ']' if '.' in f else f for f in fields])
        assert isinstance(value, float), name
    selected = root.find('Plugins/plugin/selected_topics').get('value').split(';')
    assert set(selected) - {DIAGNOSTICS} <= set(first_messages)
    assert DIAGNOSTICS in selected
    keys = {key for _, _, key in plotjuggler_diagnostics(root)}
    assert {'lateness_p99_us', 'cpu_percent', 'ticks_late_total'} <= keys


def test_plotjuggler_snippets_convert_units() -> None:
    root = ET.parse(PLOTJUGGLER).getroot()
    functions = {s.get('name'): s.findtext('function') for s in root.iter('snippet')}
    assert functions['pA [bar]'] == 'return (value - 101325) / 100000'
    assert functions['x [mm]'] == 'return value * 1000'
    assert functions['qA [l/min]'] == 'return value * 60000'
