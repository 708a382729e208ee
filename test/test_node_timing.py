"""The plant's timing helpers: latency histograms and real-time scheduling of every thread."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_graph_support import fifo_permitted

from hydrobench.nodes.common import LatencyStats, NodeConfigError, RealtimeScheduling

REPO = Path(__file__).resolve().parents[1]


def _numpy_percentile_us(ns: np.ndarray, q: float) -> float:
    """The q-th percentile (us) by numpy, floored as the histogram's bin edges floor."""
    return float(np.percentile(ns // 1000, q, method='inverted_cdf'))


def test_percentiles_match_numpy_to_the_bin() -> None:
    rng = np.random.default_rng(3)
    ns = np.concatenate([rng.gamma(4.0, 15_000.0, 5000), rng.uniform(0, 3e6, 50)])
    ns = ns.astype(np.int64)
    stats = LatencyStats()
    for value in ns:
        stats.add(int(value))
    n, p50, p99, top = stats.total()
    assert n == ns.size
    assert p50 == _numpy_percentile_us(ns, 50)
    assert p99 == _numpy_percentile_us(ns, 99)
    assert top == ns.max() / 1e3


def test_window_is_emptied_and_total_kept() -> None:
    stats = LatencyStats()
    for us in (10, 20, 30):
        stats.add(us * 1000)
    n, p50, _, top = stats.window()
    assert (n, p50, top) == (3, 20.0, 30.0)
    assert np.isnan(stats.window()[1])
    stats.add(500_000)
    assert stats.window() == (1, 500.0, 500.0, 500.0)
    assert stats.total()[0] == 4


def test_long_latencies_fall_in_millisecond_bins_and_overflow() -> None:
    stats = LatencyStats()
    stats.add(12_345_678)  # 12.3 ms: the 1 ms bin starting at 4096 + 8000 us
    stats.add(-5)  # a clock step backwards counts as 0
    stats.add(10**12)  # beyond the last bin: overflow, the max still exact
    n, _, p99, top = stats.total()
    assert n == 3
    assert p99 == LatencyStats.FINE_US + 1000.0 * LatencyStats.COARSE_BINS
    assert top == 1e9
    window = LatencyStats()
    window.add(12_345_678)
    assert window.window()[1] == LatencyStats.FINE_US + 8000.0


@pytest.mark.parametrize('priority', [-1, 100])
def test_priority_out_of_range_is_a_config_error(priority: int) -> None:
    with pytest.raises(NodeConfigError, match='realtime_priority'):
        RealtimeScheduling(priority)


THREADS = """
import json, os, threading, time
from hydrobench.nodes.common import RealtimeScheduling
stop = threading.Event()
early = [threading.Thread(target=stop.wait) for _ in range(3)]
for t in early: t.start()
rt = RealtimeScheduling(7)
before = len(os.listdir('/proc/self/task'))  # numpy and rclpy start threads too
first = rt.apply()
late = threading.Thread(target=stop.wait); late.start()
time.sleep(0.05)
second = rt.apply()
policy = {t: os.sched_getscheduler(int(t)) for t in os.listdir('/proc/self/task')}
prio = {t: os.sched_getparam(int(t)).sched_priority for t in policy}
stop.set()
print(json.dumps({'before': before, 'first': first, 'second': second, 'error': rt.error,
                  'policy': policy, 'prio': prio, 'fifo': os.SCHED_FIFO}))
"""


def _in_child(script: str) -> dict:
    """Run ``script`` in a child process (the test runner itself must not become
    real-time); the JSON it prints."""
    run = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                         timeout=60, env={**os.environ, 'PYTHONPATH': os.pathsep.join(
                             [str(REPO), os.environ.get('PYTHONPATH', '')])})
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_every_thread_becomes_fifo_including_later_ones() -> None:
    found = _in_child(THREADS)
    if not fifo_permitted():
        assert found['error'] and found['first'] == 0
        assert set(found['policy'].values()) == {os.SCHED_OTHER}
        return
    assert found['error'] == ''
    assert found['before'] >= 4  # the main thread and the three early ones at least
    assert found['first'] == found['before']
    assert found['second'] == found['first'] + 1  # ... and the one started after
    assert set(found['policy'].values()) == {found['fifo']}
    assert set(found['prio'].values()) == {7}


def test_a_window_emptied_after_a_long_latency_forgets_it() -> None:
    stats = LatencyStats()
    stats.add(3_500_000)  # 3.5 ms, the window's largest: its bin must be emptied too
    stats.add(10_000)
    assert stats.window()[3] == 3500.0
    for us in (10, 11, 12, 13):
        stats.add(us * 1000)
    assert stats.window() == (4, 11.0, 13.0, 13.0)  # inverted CDF: p50 of 10-13 is 11
    n, p50, p99, top = stats.total()
    assert (n, p50, top) == (6, 11.0, 3500.0)
    assert p99 == 3500.0


LEAD = """
import json, os, threading
from hydrobench.nodes.common import RealtimeScheduling
out = {}
for priority in (7, 99):
    rt = RealtimeScheduling(priority)
    stop, got = threading.Event(), {}
    def tick_thread():
        rt.apply()
        got['lead'] = rt.lead()
        got['tid'] = threading.get_native_id()
        stop.wait()
    t = threading.Thread(target=tick_thread); t.start()
    while 'tid' not in got and t.is_alive(): t.join(0.01)
    rt.apply()  # a later pass leaves the leading thread where it is
    prio = {int(x): os.sched_getparam(int(x)).sched_priority for x in os.listdir('/proc/self/task')}
    out[priority] = {'lead': got.get('lead'), 'error': rt.error,
                     'tick': prio.pop(got.get('tid'), None), 'others': sorted(set(prio.values()))}
    stop.set(); t.join()
print(json.dumps(out))
"""


def test_the_tick_thread_leads_the_others_by_one_priority() -> None:
    found = _in_child(LEAD)
    if not fifo_permitted():
        assert found['7']['error'] and found['7']['lead'] == 0  # fails soft: no exception
        return
    assert found['7'] == {'lead': 8, 'error': '', 'tick': 8, 'others': [7]}
    assert found['99'] == {'lead': 99, 'error': '', 'tick': 99, 'others': [99]}
