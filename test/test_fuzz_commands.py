"""Generated bad commands on the plant's topics: NaN, Inf, huge values, malformed CDR, bursts,
setpoint blocks out of order or with a tick index that is no tick.

The rules are tested as functions (``filter_command``, ``ahead_problem``) with generated
values, then bursts of generated messages go through an in-process plant node's callbacks
(as test/test_plant_node.py does it: no graph, publishers stubbed): the node never raises,
counts what it rejected and clamped as an independent decoding of the bytes says, and what
it applies is always a finite command within +-10 V. HYDROBENCH_FUZZ_EXAMPLES raises the
number of cases (tools/fuzz_inputs.py).
"""

from __future__ import annotations

import math
import random
import struct
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from fuzz_support import JUNK_NUMBERS, fuzz_examples, fuzz_settings, outcome
from hypothesis import example, given
from hypothesis import strategies as st

pytestmark = pytest.mark.ros

pytest.importorskip('rclpy')

from test_plant_node import SCENARIO, FakeTime, plant_node  # noqa: E402

from hydrobench.nodes import common as C  # noqa: E402
from hydrobench.nodes.plant import COMMAND_LIMIT_V, ahead_problem, filter_command  # noqa: E402

NS = 1_000_000_000
MS = 1_000_000

any_float = st.one_of(st.floats(), st.sampled_from([x for x in JUNK_NUMBERS
                                                     if abs(x) < 1e308 or x != x]).map(float),
                      st.floats(-20.0, 20.0))


# ---- the rules as functions ----------------------------------------------------------------

@fuzz_settings(300)
@given(any_float, st.floats(-COMMAND_LIMIT_V, COMMAND_LIMIT_V))
@example(math.nan, 3.0)
@example(-math.inf, -2.0)
@example(10.0, 0.0)
@example(-10.000000000000002, 0.0)
@example(5e-324, 0.0)
def test_filter_command_applies_a_finite_command_within_the_limit(value: float,
                                                                  held: float) -> None:
    applied, verdict = filter_command(value, held)
    assert math.isfinite(applied) and abs(applied) <= COMMAND_LIMIT_V
    if not math.isfinite(value):
        assert (verdict, applied) == ('rejected', held)
    elif abs(value) > COMMAND_LIMIT_V:
        assert verdict == 'clamped' and applied == math.copysign(COMMAND_LIMIT_V, value)
    else:
        assert (verdict, applied) == ('ok', value)


@fuzz_settings(300)
@given(any_float | st.integers(-10**6, 10**6).map(float), st.integers(0, 10**5),
       st.integers(-1, 10**5))
@example(math.nan, 0, 100)
@example(1e300, 0, -1)
@example(2.5, 0, 100)
def test_ahead_problem_takes_whole_ticks_within_the_run(first: float, expected: int,
                                                         final_tick: int) -> None:
    problem = ahead_problem(first, expected, final_tick)
    whole = math.isfinite(first) and first == math.floor(first)
    last = final_tick + 1 if final_tick >= 0 else expected + C.AHEAD_TICKS
    assert (problem == '') == (whole and 0 <= first <= last), (first, problem)
    if problem:
        assert '\n' not in problem and 'first tick' in problem


# ---- bursts into a plant node ----------------------------------------------------------

def _decoded(raw: bytes) -> float:
    """The std_msgs/Float64 of CDR bytes as the wire format says (NaN if too short)."""
    if len(raw) < 12:
        return math.nan
    return struct.unpack_from('<d' if raw[1] == 1 else '>d', raw, 4)[0]


@st.composite
def payloads(draw: st.DrawFn) -> bytes:
    """A command's bytes: a sound CDR Float64 (either byte order) or a malformed one."""
    kind = draw(st.sampled_from(['le', 'le', 'le', 'be', 'short', 'long', 'junk']))
    value = draw(any_float)
    if kind == 'le':
        return b'\x00\x01\x00\x00' + struct.pack('<d', value)
    if kind == 'be':
        return b'\x00\x00\x00\x00' + struct.pack('>d', value)
    if kind == 'short':
        return (b'\x00\x01\x00\x00' + struct.pack('<d', value))[:draw(st.integers(0, 11))]
    if kind == 'long':
        return b'\x00\x01\x00\x00' + struct.pack('<d', value) + draw(st.binary(max_size=16))
    return draw(st.binary(max_size=24))


bursts = st.lists(st.tuples(payloads(), st.integers(0, 3 * NS // 2)), min_size=1, max_size=40)


def _expected(burst: list[tuple[bytes, int]], held: float) -> SimpleNamespace:
    rejected = clamped = 0
    for raw, _ in burst:
        value = _decoded(raw)
        if not math.isfinite(value):
            rejected += 1
        else:
            clamped += abs(value) > COMMAND_LIMIT_V
            held = max(-COMMAND_LIMIT_V, min(COMMAND_LIMIT_V, value))
    return SimpleNamespace(rejected=rejected, clamped=clamped, held=held)


def test_bursts_of_bad_commands_in_real_time(ros_env: dict[str, str],
                                             monkeypatch: pytest.MonkeyPatch,
                                             tmp_path: Path) -> None:
    """Real time: each command is filtered as it comes; the tick applies the held one.
    Each case runs the next tick (its own scheduled time, one period after the last), on
    a scenario long enough for every case: a wall-clock tick had ended the 6 s run after
    some 6,000 cases, and no later tick applied anything."""
    from hydrobench.nodes import plant, plant_realtime

    clock = FakeTime()
    monkeypatch.setattr(plant, 'time', clock)
    monkeypatch.setattr(plant_realtime, 'time', clock)
    cases = fuzz_examples(80)
    long = tmp_path / 'long_step.yaml'
    bench = SCENARIO.parent.parent / 'bench.yaml'
    long.write_text(SCENARIO.read_text().replace('duration: 6 s', f'duration: '
                                                 f'{2 * cases / 1000 + 5:g} s').replace(
        'bench: ../bench.yaml', f'bench: {bench}'))
    tick_ns = [time.time_ns()]
    with plant_node('clock_mode:=realtime', f'scenario:={long}') as node:

        @fuzz_settings(80)
        @given(bursts)
        def burst_run(burst: list[tuple[bytes, int]]) -> None:
            node.rejected, node.clamped = C.Burst(), C.Burst()
            node.received, held = 0, node.good_command
            node.log.lines.clear()
            node.arrivals.clear()
            for raw, gap in burst:
                clock.ns += gap
                node._on_command(raw)
            want = _expected(burst, held)
            assert node.received == len(burst)
            assert (node.rejected.count, node.clamped.count) == (want.rejected, want.clamped)
            assert node.good_command == want.held
            assert all(math.isfinite(v) and abs(v) <= COMMAND_LIMIT_V
                       for _, v, _ in node.arrivals)
            bursts_started = 1 + sum(1 for _, gap in burst[1:] if gap > C.BURST_GAP_NS)
            warned = node.log.count('warn', 'rejecting') + node.log.count('warn', 'clamping')
            assert warned <= 2 * bursts_started + 2
            node.applied.clear()
            tick_ns[0] += node.period_ns
            node._tick(tick_ns[0], tick_ns[0])
            assert node.applied
            assert all(math.isfinite(c) and abs(c) <= COMMAND_LIMIT_V for _, c in node.applied)

        burst_run()
        assert node.k > 0  # the ticks ran


def test_bursts_of_bad_commands_and_setpoints_in_lockstep(ros_env: dict[str, str]) -> None:
    """Lockstep: every command drives one tick with its filtered value; setpoint blocks out
    of order, repeated or with a bad first tick are taken or ignored, never raised."""
    with plant_node('clock_mode:=lockstep', 'watchdog_timeout:=100.0') as node:
        node._start()
        final = node.final_tick
        runs: list[int] = []

        @fuzz_settings(100, share=0.1)
        @given(st.lists(payloads(), min_size=1, max_size=20),
               st.lists(st.tuples(any_float, st.lists(any_float, max_size=5)), max_size=6))
        @example([b'\x00\x01\x00\x00' + struct.pack('<d', math.nan)],
                 [(math.nan, [1.0]), (math.inf, [1.0]), (1e300, [1.0]), (-5.0, [1.0])])
        def burst_run(commands: list[bytes], blocks: list[tuple[float, list[float]]]) -> None:
            for first, values in blocks:
                node._on_ahead(SimpleNamespace(data=[first, *values]))
            assert len(node.setpoints) <= final + 1 + 5  # a block of 5 at the last tick + 1
            k, held = node.k, node.good_command
            node.applied.clear()
            for raw in commands:
                node._on_command(raw)
            if node.finished:
                return
            runs.append(len(commands))
            want = _expected([(raw, 0) for raw in commands], held)
            assert node.k == k + len(commands)
            assert all(math.isfinite(c) and abs(c) <= COMMAND_LIMIT_V for _, c in node.applied)
            assert node.good_command == want.held
            assert node.applied[-1][1] == want.held  # the last finite one, clamped

        burst_run()
        assert sum(runs) > 0 and node.k >= sum(runs)  # the commands drove ticks


# ---- live: a generated burst on the command topic of a running graph ---------------------

RAW_SENDER = """
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
rclpy.init()
node = rclpy.create_node('fuzz_sender')
pub = node.create_publisher(Float64, '/bench/valve/command',
                            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
deadline = time.monotonic() + 60
while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.3)
for line in sys.stdin.read().split():
    try:
        pub.publish(bytes.fromhex(line))  # as they are, well formed or not
    except Exception as exc:  # DDS refuses some (Fast DDS: more than the type's 12 bytes)
        print('refused', line, type(exc).__name__, file=sys.stderr)
        continue
    print(line, flush=True)
    time.sleep(0.001)
pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
node.destroy_node()
rclpy.shutdown()
"""


def random_payload(rng: random.Random) -> bytes:
    """One command's bytes of the kinds ``payloads`` generates, from ``rng``."""
    value = rng.choice([rng.uniform(-20.0, 20.0), rng.choice(FLOAT_JUNK),
                        struct.unpack('<d', rng.randbytes(8))[0]])
    kind = rng.choice(['le', 'le', 'le', 'be', 'short', 'long', 'junk'])
    sound = b'\x00\x01\x00\x00' + struct.pack('<d', value)
    return {'le': sound, 'be': b'\x00\x00\x00\x00' + struct.pack('>d', value),
            'short': sound[:rng.randrange(1, 12)], 'long': sound + rng.randbytes(8),
            'junk': rng.randbytes(rng.randrange(1, 24))}[kind]


LE_HEAD, BE_HEAD = b'\x00\x01\x00\x00', b'\x00\x00\x00\x00'
FLOAT_JUNK = [x for x in JUNK_NUMBERS if abs(x) < 1e308 or x != x]


def test_live_burst_of_generated_commands(ros_env: dict[str, str], tmp_path: Path) -> None:
    """300 generated payloads (a fixed seed) on /bench/valve/command of a real-time graph:
    every node ends 0, the plant counts as the bytes say, the bag reads back."""
    from test_graph_support import (
        BENCH,
        diagnostics,
        dump_logs,
        record_diagnostics,
        start_graph,
    )

    from hydrobench.config.scenario import load_scenario
    from hydrobench.io.measurements import read_measurement
    from hydrobench.nodes.graph import node_env

    rng = random.Random(24)
    burst = [random_payload(rng) for _ in range(300)]
    generated = _expected([(raw, 0) for raw in burst], 0.0)
    assert generated.rejected > 30 and generated.clamped > 10  # the burst holds both kinds
    path = tmp_path / 'step.yaml'
    path.write_text(f'bench: {BENCH}\ncircuit: open_loop\nduration: 5 s\n'
                    'stimulus: {kind: steps, initial: 0 V, steps: []}\n')
    bag, logs = tmp_path / 'bag', tmp_path / 'logs'
    # the sender first: it sends once the plant and the recorder subscribed (the plant
    # takes commands before tick 0 too), and the plant's tick 0 waits for its publisher as
    # for the signal's: a sender slow to start (one core busy, the plant SCHED_FIFO on the
    # other) had sent nothing before a 3 s run was over
    sender = subprocess.Popen([sys.executable, '-c', RAW_SENDER], env=node_env(),
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True)
    graph = None
    try:
        graph = start_graph(load_scenario(path), bag, 'realtime', logs,
                            overrides={**record_diagnostics(),
                                       'plant': {'expect_command_publishers': 2}})
        out, err = sender.communicate('\n'.join(raw.hex() for raw in burst), timeout=90)
        assert sender.returncode == 0, err
        sent = [bytes.fromhex(line) for line in out.split()]
        result = graph.wait(60)
    except Exception as exc:
        raise AssertionError(f'{exc}\n{dump_logs(logs)}') from exc
    finally:
        sender.kill()
        sender.wait()
        if graph is not None:
            graph.close()
    assert set(result.returncodes.values()) == {0}, (result.returncodes, dump_logs(logs))
    assert len(sent) >= 200, err  # the most of them went out
    # the sound messages all arrive (reliable) and count; DDS may drop or cut what is no
    # CDR on the way, so of the others no more than that they count once at most
    sound = _expected([(raw, 0) for raw in sent
                       if len(raw) == 12 and raw[:4] in (LE_HEAD, BE_HEAD)], 0.0)
    final = diagnostics(bag)[-1]
    rejected, clamped = int(final['commands_rejected']), int(final['commands_clamped'])
    assert rejected >= sound.rejected and clamped >= sound.clamped, final
    assert rejected + clamped <= len(sent), final
    assert final['solver'] == 'ok'
    run = outcome(lambda: read_measurement(bag), [str(bag)])
    assert not isinstance(run, Exception), run
    assert np.all(np.isfinite(run.signals['position'].values))
