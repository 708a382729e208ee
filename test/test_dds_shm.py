"""The shared memory dead DDS processes leave (hydrobench.nodes.dds_shm): what a live
process holds or has open stays, a dead participant's segment and a dead port go (the
port a killed node left without a lock file too, which hung every later node), files
younger than the grace time stay; the launcher cleans before it starts a graph."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_graph_support import OPEN_LOOP, run_graph, write_scenario

from hydrobench.config.scenario import load_scenario
from hydrobench.nodes import dds_shm

HOLD = """
import fcntl, sys, time
locks = [open(p, 'ab') for p in sys.argv[2:]]
for f in locks:
    fcntl.flock(f, fcntl.LOCK_EX)
opened = open(sys.argv[1], 'rb')
print('ready', flush=True)
time.sleep(60)
"""


def _files(directory: Path, *names: str, age_s: float = 60.0) -> list[Path]:
    paths = []
    for name in names:
        path = directory / name
        path.write_bytes(b'\0' * 16)
        then = time.time() - age_s
        os.utime(path, (then, then))
        paths.append(path)
    return paths


def _holder(opened: Path, *locked: Path) -> subprocess.Popen[str]:
    """A live process that holds the locks of ``locked`` and has ``opened`` open."""
    proc = subprocess.Popen([sys.executable, '-c', HOLD, str(opened), *map(str, locked)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == 'ready'
    return proc


def test_dead_files_go_and_live_or_young_ones_stay(tmp_path: Path) -> None:
    live_seg, live_lock = _files(tmp_path, 'fastdds_00000000000000aa',
                                 'fastdds_00000000000000aa_el')
    dead = _files(tmp_path, 'fastdds_00000000000000bb', 'fastdds_00000000000000bb_el')
    young = _files(tmp_path, 'fastdds_00000000000000cc', 'fastdds_00000000000000cc_el',
                   age_s=1.0)
    live_port = _files(tmp_path, 'fastdds_port7000', 'fastdds_port7000_el',
                       'sem.fastdds_port7000_mutex')
    dead_port = _files(tmp_path, 'fastdds_port7001', 'fastdds_port7001_el',
                       'sem.fastdds_port7001_mutex')
    bare_port = _files(tmp_path, 'fastdds_port7003', 'sem.fastdds_port7003_mutex')
    open_port = _files(tmp_path, 'fastdds_port7004', 'sem.fastdds_port7004_mutex')
    other = _files(tmp_path, 'sem.GSuxfn', 'lttng-ust-wait-6')
    holder = _holder(open_port[0], live_lock, live_port[1])
    try:
        cleaned = dds_shm.clean_dead_files(tmp_path)
        kept = {p.name for p in tmp_path.iterdir()}
    finally:
        holder.kill()
        holder.wait()
    assert cleaned == dds_shm.Cleaned(segments=1, ports=2)
    gone = {p.name for p in dead + dead_port + bare_port}
    assert not gone & kept
    assert {p.name for p in [live_seg, live_lock, *young, *live_port, *open_port, *other]
            } <= kept
    # once the holder is gone, what it held is dead too
    assert dds_shm.clean_dead_files(tmp_path) == dds_shm.Cleaned(segments=1, ports=2)
    assert {p.name for p in tmp_path.iterdir()} == {p.name for p in young + other}


@pytest.mark.ros
def test_the_launcher_removes_dead_shared_memory_before_the_nodes_start(
        ros_env: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shm = tmp_path / 'shm'
    shm.mkdir()
    _files(shm, 'fastdds_00000000000000dd', 'fastdds_00000000000000dd_el',
           'fastdds_port7003', 'sem.fastdds_port7003_mutex')
    monkeypatch.setattr(dds_shm, 'SHM_DIR', shm)
    path = write_scenario(tmp_path, OPEN_LOOP, 0.3, 'open_loop_step')
    result = run_graph(load_scenario(path), tmp_path / 'bag', 'lockstep', tmp_path / 'logs')
    assert all(code == 0 for code in result.returncodes.values()), result.returncodes
    assert list(shm.iterdir()) == []
    [line] = result.housekeeping
    assert '1 participant segment(s), 1 port(s)' in line and str(shm) in line
    assert result.notes == []
