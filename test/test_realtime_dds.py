"""The plant process's Fast DDS writer profile: frequent heartbeats, the user's own kept."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from hydrobench.nodes import dds_profile as D

NS = '{http://www.eprosima.com}'


def _heartbeat_ns(xml: str) -> int:
    """The default writer profile's heartbeat period (ns) read back from the XML."""
    root = ET.fromstring(xml)
    (writer,) = root.iter(f'{NS}data_writer')
    assert writer.get('is_default_profile') == 'true'
    period = writer.find(f'{NS}times/{NS}heartbeat_period')
    return int(period.find(f'{NS}sec').text) * 10**9 + int(period.find(f'{NS}nanosec').text)


@pytest.mark.parametrize('period_ns', [20_000_000, 2_500_000_000])
def test_profile_holds_the_heartbeat_period(period_ns: int) -> None:
    assert _heartbeat_ns(D.writer_profile(period_ns)) == period_ns


def test_profile_is_named_while_inside_and_removed_after(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for name in ('RMW_IMPLEMENTATION', D.PROFILE_VARIABLE, 'FASTRTPS_DEFAULT_PROFILES_FILE',
                 'RMW_FASTRTPS_USE_QOS_FROM_XML'):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.chdir(tmp_path)
    with D.frequent_heartbeats() as applied:
        assert applied
        path = Path(os.environ[D.PROFILE_VARIABLE])
        assert _heartbeat_ns(path.read_text()) == D.HEARTBEAT_PERIOD_NS
    assert D.PROFILE_VARIABLE not in os.environ
    assert not path.exists()


@pytest.mark.parametrize(('variable', 'value'), [
    (D.PROFILE_VARIABLE, '/somewhere/mine.xml'),
    ('FASTRTPS_DEFAULT_PROFILES_FILE', '/somewhere/mine.xml'),
    ('RMW_FASTRTPS_USE_QOS_FROM_XML', '1'),
    ('RMW_IMPLEMENTATION', 'rmw_cyclonedds_cpp'),
])
def test_the_users_configuration_is_left_alone(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, variable: str, value: str) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv(variable, value)
    before = dict(os.environ)
    with D.frequent_heartbeats() as applied:
        assert not applied
        assert dict(os.environ) == before
    assert dict(os.environ) == before


def test_a_profile_file_in_the_working_directory_is_left_alone(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(D.PROFILE_VARIABLE, raising=False)
    monkeypatch.delenv('RMW_IMPLEMENTATION', raising=False)
    (tmp_path / 'DEFAULT_FASTDDS_PROFILES.xml').write_text('<dds/>')
    monkeypatch.chdir(tmp_path)
    with D.frequent_heartbeats() as applied:
        assert not applied
        assert D.PROFILE_VARIABLE not in os.environ


def test_fast_rtps_is_the_middleware_it_configures(monkeypatch: pytest.MonkeyPatch,
                                                   tmp_path: Path) -> None:
    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    assert D.user_configured(os.environ, tmp_path) == ''
    monkeypatch.setenv('RMW_IMPLEMENTATION', 'rmw_zenoh_cpp')
    assert 'rmw_zenoh_cpp' in D.user_configured(os.environ, tmp_path)
