"""Fast DDS writer heartbeats every 20 ms in each bench node process (``common.run``).

A reliable Fast DDS writer announces what it sent with a heartbeat every 3 s, and with
one piggybacked on the data every 64 KiB of samples, about 680 ticks of a 96-byte joint
state. The reader answers each heartbeat with one ACKNACK that acknowledges all those
samples, and while the writer retires them ``publish`` waits (apparently on a lock the
writer's receive thread holds): measured in the real-time plant, the tick's publish then
took 1-2.7 ms every 682 ticks, under 0.1 ms of it CPU, and the next tick woke more than
a period late. Those were the plant's late ticks. A bare rclpy publisher at 1 kHz shows
the same (96-byte samples, depth 1000: 0.8-1.7 ms every ~600 publishes); a writer of
depth 100, or of 300-byte samples, showed none (fewer samples per acknowledgement).

``frequent_heartbeats()`` makes the writers of this process send a heartbeat every
HEARTBEAT_PERIOD_NS, so an ACKNACK retires about 20 samples at 1 kHz and publish never
waits long. It gives Fast DDS a default writer profile (an XML file named by
FASTDDS_DEFAULT_PROFILES_FILE, read when the process's DDS participant is created); the
ROS QoS of each writer (reliability, history, depth, durability) still comes from rclpy
and overrides the profile, so only the heartbeat period changes. Nothing is done if the
user configures Fast DDS by XML already (that variable, the FastRTPS one, a
DEFAULT_FASTDDS_PROFILES.xml in the working directory, RMW_FASTRTPS_USE_QOS_FROM_XML)
or runs another middleware.

Every node process has it, not only the plant: a sample that reaches a reader before the
reader has matched its writer (discovery finishes on each side at its own moment) is
dropped and sent again only after the writer's next heartbeat: with the default up to 3 s
at the start of a run (the signal sends its first setpoints as soon as its writer sees the
plant's reader), with this profile at most 20 ms.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

HEARTBEAT_PERIOD_NS = 20_000_000
"""Heartbeat period of every reliable writer of the process, ns (Fast DDS default 3 s)."""

PROFILE_VARIABLE = 'FASTDDS_DEFAULT_PROFILES_FILE'

_PROFILE = """\
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="hydrobench_writer" is_default_profile="true">
      <times>
        <heartbeat_period><sec>{sec}</sec><nanosec>{nanosec}</nanosec></heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
"""


def writer_profile(period_ns: int = HEARTBEAT_PERIOD_NS) -> str:
    """The Fast DDS XML of a default writer profile with heartbeats every ``period_ns``."""
    sec, nanosec = divmod(period_ns, 1_000_000_000)
    return _PROFILE.format(sec=sec, nanosec=nanosec)


def uses_fast_dds(environ: Mapping[str, str]) -> bool:
    """Whether processes with ``environ`` run Fast DDS (the default middleware)."""
    rmw = environ.get('RMW_IMPLEMENTATION', '')
    return not rmw or 'fastrtps' in rmw


def user_configured(environ: dict[str, str] | os._Environ[str], cwd: Path) -> str:
    """Why the process's own Fast DDS configuration is left alone ('' if it is not)."""
    if not uses_fast_dds(environ):
        return f'RMW_IMPLEMENTATION={environ["RMW_IMPLEMENTATION"]}'
    for name in (PROFILE_VARIABLE, 'FASTRTPS_DEFAULT_PROFILES_FILE',
                 'RMW_FASTRTPS_USE_QOS_FROM_XML'):
        if environ.get(name):
            return f'{name} is set'
    for name in ('DEFAULT_FASTDDS_PROFILES.xml', 'DEFAULT_FASTRTPS_PROFILES.xml'):
        if (cwd / name).exists():
            return f'{name} in the working directory'
    return ''


@contextlib.contextmanager
def frequent_heartbeats(period_ns: int = HEARTBEAT_PERIOD_NS) -> Iterator[bool]:
    """While inside, DDS participants created in this process use the heartbeat profile.

    Yields whether it applies (see ``user_configured``). Afterwards the variable is
    restored and the profile file removed.
    """
    if user_configured(os.environ, Path.cwd()):
        yield False
        return
    fd, path = tempfile.mkstemp(prefix='hydrobench_fastdds_', suffix='.xml')
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(writer_profile(period_ns))
        os.environ[PROFILE_VARIABLE] = path
        yield True
    finally:
        os.environ.pop(PROFILE_VARIABLE, None)
        with contextlib.suppress(OSError):
            os.unlink(path)
