"""Benchmark of bag writing: the bulk writer against the per-message one, in one process.

In this process (CPU time, which the load of a shared machine disturbs less than wall time),
the same plant samples (default 120 s at 1 kHz: 11 messages a tick, Float64, FluidPressure
and JointState) are written three ways, each into a fresh bag:

* baseline: ``write_sample`` once a tick (the per-message writer, struct-packed records),
* reference: the mcap library's ``Writer.add_message`` fed the very same CDR payloads,
  already serialised (what the container alone costs in mcap's own writer),
* candidate: ``io.samples.write_samples`` (numpy-serialised blocks, ``BagWriter.write_block``).

The two bags of the baseline and the candidate are compared byte for byte. Then, each in a
fresh interpreter (wall time, CPU time and peak RSS of that process, from ``os.wait4``):

* ``hydrobench simulate`` of open_loop_step, of a 120 s and a 10-min open-loop square wave
  at 1 kHz output (streamed: integrated and written chunk by chunk), the 10-min run with
  the adaptive integrator, and two baselines: the 120 s run through the per-message sink
  (time) and the 10-min run kept in memory, as the Python API's ``hb.simulate`` without a
  bag holds it, then written with ``Run.write_bag`` (peak RSS);
* ``hydrobench import`` of the bench_data CSV (10 min, 7 signals, 1 kHz) and the same import
  writing the messages one by one (baseline); ``hydrobench compare`` of the bag and the CSV
  (with a bytecode cache, as an installed package starts: best of two runs after a first,
  each next to ``python -c "import numpy"``, the baseline of the VM's speed).

In this process too, the integration alone (``--seconds`` of the square wave in one
compiled call, CPU time per 1 kHz tick, best of three): the fixed-step kernel the plant
node runs and the adaptive one, with their RODAS3 steps per tick.

On a shared machine wall times swing with the load; CPU times much less.

Run: PYTHONPATH=. python benchmarks/bench_io.py [--seconds 120] [--long-minutes 10]
     [--csv-minutes 10] [--no-process] [--only data] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
STEP = REPO / 'config' / 'scenarios' / 'open_loop_step.yaml'
SQUARE = """\
description: open-loop square wave, {seconds:g} s
bench: {bench}
circuit: open_loop
duration: {seconds:g} s
rate: 1000 Hz
output_rate: 1000 Hz
stimulus: {{kind: square, amplitude: 2 V, frequency: 0.5 Hz}}
"""
PER_MESSAGE_IMPORT = """\
import sys
import numpy as np
from hydrobench.io import BagWriter
from hydrobench.io.bag_export import run_columns
from hydrobench.io.measurements import read_measurement
run = read_measurement(sys.argv[1], sys.argv[2])
cols = run_columns(run)
custom = {'hydrobench.import.source': sys.argv[1], 'hydrobench.import.mapping': sys.argv[2]}
with BagWriter(sys.argv[3], custom_data=custom) as bag:
    t = np.concatenate([c.t_ns for c in cols])
    which = np.concatenate([np.full(len(c.t_ns), k) for k, c in enumerate(cols)])
    index = np.concatenate([np.arange(len(c.t_ns)) for c in cols])
    for t_ns, k, i in zip(*(a[np.lexsort((which, t))].tolist() for a in (t, which, index))):
        c = cols[k]
        if c.msgtype == 'sensor_msgs/msg/JointState':
            bag.write_joint_state(c.topic, t_ns, c.names, *(
                [] if v is None else [float(v[i])] for v in c.values))
        elif c.msgtype == 'sensor_msgs/msg/FluidPressure':
            bag.write_fluid_pressure(c.topic, t_ns, float(c.values[0][i]))
        else:
            bag.write_float64(c.topic, t_ns, float(c.values[0][i]))
"""
IN_MEMORY = """\
import sys
from hydrobench.simulation.runs import simulate
simulate(sys.argv[1]).write_bag(sys.argv[2])
"""
PER_MESSAGE_SINK = """\
import sys
from hydrobench.config.scenario import load_scenario
from hydrobench.io import BagWriter
from hydrobench.io.samples import write_sample
from hydrobench.simulation.offline import run
scenario = load_scenario(sys.argv[1])
with BagWriter(sys.argv[2]) as writer:
    def sink(t_ns, sample, setpoint):
        write_sample(writer, t_ns, sample, scenario.actuator, setpoint)
    run(scenario, sink=sink, progress=False)
"""


def synthetic(ticks: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Times (ns) and plausible plant columns (SI) for ``ticks`` samples at 1 kHz."""
    from hydrobench.io.samples import SINK_FIELDS

    rng = np.random.default_rng(3)
    t_ns = np.arange(ticks, dtype=np.int64) * 1_000_000
    cols = {name: rng.normal(1e5 if name.startswith('p_') else 0.0, 1.0, ticks)
            for name in SINK_FIELDS}
    return t_ns, cols


def per_message(path: Path, t_ns: np.ndarray, cols: dict[str, np.ndarray]) -> int:
    """The baseline: one ``write_sample`` call a tick."""
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import SINK_FIELDS, write_sample
    from hydrobench.simulation.plant import Sample

    zero = dict.fromkeys(Sample.__dataclass_fields__, 0.0)
    rows = [Sample(**{**zero, **dict(zip(SINK_FIELDS, r, strict=True))})
            for r in np.column_stack([cols[n] for n in SINK_FIELDS]).tolist()]
    start = time.process_time()
    with BagWriter(path) as writer:
        for t, sample in zip(t_ns.tolist(), rows, strict=True):
            write_sample(writer, t, sample, 'cylinder')
    return time.process_time() - start


def bulk(path: Path, t_ns: np.ndarray, cols: dict[str, np.ndarray]) -> float:
    """The candidate: ``write_samples`` in blocks of 16384 ticks, as the offline run does."""
    from hydrobench.io import BagWriter
    from hydrobench.io.samples import write_samples

    start = time.process_time()
    with BagWriter(path) as writer:
        for lo in range(0, len(t_ns), 1 << 14):
            part = slice(lo, lo + (1 << 14))
            write_samples(writer, t_ns[part], {k: v[part] for k, v in cols.items()},
                          'cylinder')
    return time.process_time() - start


def mcap_library(path: Path, bag: Path) -> tuple[float, int]:
    """The reference: mcap's Writer.add_message with the payloads read from ``bag``."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with (bag / f'{bag.name}.mcap').open('rb') as fobj:
        reader = make_reader(fobj)
        summary = reader.get_summary()
        assert summary is not None
        messages = [(m.channel_id, m.log_time, m.data)
                    for _, _, m in reader.iter_messages(log_time_order=False)]
    start = time.process_time()
    with path.open('wb') as out:
        writer = Writer(out, chunk_size=1 << 20, compression='none')
        writer.start(profile='ros2', library='bench')
        for sid, schema in summary.schemas.items():
            writer.register_schema(schema.name, schema.encoding, schema.data)
            del sid
        for cid, ch in summary.channels.items():
            writer.register_channel(ch.topic, ch.message_encoding, ch.schema_id, ch.metadata)
            del cid
        add = writer.add_message
        for cid, t, data in messages:
            add(cid, t, data, t)
        writer.finish()
    return time.process_time() - start, len(messages)


def per_tick(seconds: float) -> dict[str, dict[str, float]]:
    """CPU time per tick of the square wave's schedule in one compiled call, each method."""
    from hydrobench.config.scenario import load_scenario
    from hydrobench.simulation.offline import make_plant, open_loop_schedule

    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        path = Path(tmp) / 'square.yaml'
        path.write_text(SQUARE.format(seconds=seconds, bench=REPO / 'config' / 'bench.yaml'))
        scenario = load_scenario(path)
    times, commands, record = open_loop_schedule(scenario)
    for method in ('fixed', 'adaptive'):
        best, steps = float('inf'), 0
        for _ in range(4):  # the first call compiles or loads the kernels
            plant = make_plant(scenario)
            plant.integrator.method = method
            start = time.process_time()
            plant.run_schedule(times, commands, record)
            best = min(best, time.process_time() - start)
            steps = plant.integrator.stats.steps
        ticks = len(times) - 1
        out[method] = {'us_per_tick': 1e6 * best / ticks, 'steps_per_tick': steps / ticks}
    return out


def in_process(seconds: float) -> dict[str, object]:
    """The three writers on the same samples; rates and ratios."""
    ticks = int(seconds * 1000)
    t_ns, cols = synthetic(ticks)
    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        base_bag, bulk_bag = Path(tmp) / 'a' / 'bag', Path(tmp) / 'b' / 'bag'
        base_bag.parent.mkdir()
        bulk_bag.parent.mkdir()
        bulk(Path(tmp) / 'warm', t_ns[:2000], {k: v[:2000] for k, v in cols.items()})
        base_s = per_message(base_bag, t_ns, cols)
        bulk_s = bulk(bulk_bag, t_ns, cols)
        ref_s, count = mcap_library(Path(tmp) / 'ref.mcap', base_bag)
        same = all((base_bag / f).read_bytes() == (bulk_bag / f).read_bytes()
                   for f in ('bag.mcap', 'metadata.yaml'))
    return {'messages': count, 'identical_bytes': same,
            'per_message_s': base_s, 'mcap_library_s': ref_s, 'bulk_s': bulk_s,
            'per_message_rate': count / base_s, 'mcap_library_rate': count / ref_s,
            'bulk_rate': count / bulk_s}


def _child(argv: list[str], pycache: Path | None = None) -> dict[str, float]:
    """Wall time (s), CPU time (s) and peak RSS (MiB) of one fresh process (``pycache``: a
    bytecode cache for it, as an installed package has, even under PYTHONDONTWRITEBYTECODE)."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), os.environ.get('PYTHONPATH', '')])}
    if pycache is not None:
        env.pop('PYTHONDONTWRITEBYTECODE', None)
        env['PYTHONPYCACHEPREFIX'] = str(pycache)
    start = time.perf_counter()
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f'{argv} failed: {proc.stderr.read().decode() if proc.stderr else ""}')
    return {'wall_s': wall, 'cpu_s': usage.ru_utime + usage.ru_stime,
            'peak_rss_mib': usage.ru_maxrss / 1024}


def whole_process(seconds: float, minutes: float) -> dict[str, dict[str, float]]:
    """``hydrobench simulate`` runs, each in its own process."""
    cli = [sys.executable, '-m', 'hydrobench']
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        folder = Path(tmp)
        runs = [('open_loop_step (6 s)', STEP)]
        for label, dur in ((f'square wave {seconds:g} s', seconds),
                           (f'square wave {minutes:g} min', 60 * minutes)):
            path = folder / f'square_{dur:g}.yaml'
            path.write_text(SQUARE.format(seconds=dur, bench=REPO / 'config' / 'bench.yaml'))
            runs.append((label, path))
        for k, (label, path) in enumerate(runs):
            out[label] = _child([*cli, 'simulate', str(path), '-o', str(folder / f'b{k}'),
                                 '--quiet'])
        out[f'square wave {minutes:g} min, adaptive'] = _child(
            [*cli, 'simulate', str(runs[2][1]), '-o', str(folder / 'adaptive'), '--quiet',
             '--method', 'adaptive'])
        script = folder / 'per_message.py'
        script.write_text(PER_MESSAGE_SINK)
        out[f'square wave {seconds:g} s, per-message sink (baseline)'] = _child(
            [sys.executable, str(script), str(runs[1][1]), str(folder / 'old')])
        script = folder / 'in_memory.py'
        script.write_text(IN_MEMORY)
        out[f'square wave {minutes:g} min, in memory (RSS baseline)'] = _child(
            [sys.executable, str(script), str(runs[2][1]), str(folder / 'kept')])
    return out


def data_tools(minutes: float) -> dict[str, dict[str, float]]:
    """``hydrobench import`` and ``compare`` of the bench_data CSV, each in its own process.

    The inputs are written by a child too: a child's peak RSS counts its parent's pages at
    the fork, so this process stays small."""
    cli = [sys.executable, '-m', 'hydrobench']
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        folder = Path(tmp)
        _child([sys.executable, '-c', 'import sys; from pathlib import Path; '
                f'sys.path.insert(0, {str(REPO / "benchmarks")!r}); import bench_data; '
                f'bench_data.write_inputs(Path({str(folder)!r}), {minutes!r}, 1000.0)'])
        csv, mapping = str(folder / 'recording.csv'), str(folder / 'recording.yaml')
        new, old = folder / 'new' / 'bag', folder / 'old' / 'bag'
        old.parent.mkdir()
        out['import'] = _child([*cli, 'import', csv, '--map', mapping, '-o', str(new)])
        script = folder / 'per_message.py'
        script.write_text(PER_MESSAGE_IMPORT)
        out['import, per-message writer (baseline)'] = _child(
            [sys.executable, str(script), csv, mapping, str(old)])
        out['bulk and per-message bags identical (1 = yes)'] = {'value': float(all(
            (new / f).read_bytes() == (old / f).read_bytes()
            for f in ('bag.mcap', 'metadata.yaml')))}
        command = [*cli, 'compare', str(new), csv, '--map-cand', mapping, '--json']
        _child(command, folder / 'pycache')  # fills the bytecode cache
        numpy = [sys.executable, '-c', 'import numpy']
        runs = [(_child(numpy), _child(command, folder / 'pycache')) for _ in range(2)]
        out['import numpy (VM speed baseline, best of 2)'] = min(
            (r for r, _ in runs), key=lambda r: r['wall_s'])
        out['compare (best of 2, next to the baseline)'] = min(
            (r for _, r in runs), key=lambda r: r['wall_s'])
    return out


def _summary(figures: dict[str, object], seconds: float, minutes: float,
             csv_minutes: float) -> None:
    """Headline figures for ``make bench``'s table."""
    sys.path.insert(0, str(REPO / 'benchmarks'))
    import summary

    w = figures['writers']
    assert isinstance(w, dict)
    summary.add('io', 'bulk bag writing', w['bulk_rate'] / 1e6, 'M msg/s',
                baseline=f'per-message {w["per_message_rate"] / 1e6:.2f} M msg/s',
                ratio=w['per_message_s'] / w['bulk_s'], target='>= 1 M msg/s')
    ticks = figures['per_tick']
    assert isinstance(ticks, dict)
    summary.add('io', 'fixed-step integration per 1 kHz tick (CPU)',
                ticks['fixed']['us_per_tick'], 'us',
                baseline=f'adaptive {ticks["adaptive"]["us_per_tick"]:.2f} us')
    sim = figures.get('simulate')
    if isinstance(sim, dict):
        base = sim[f'square wave {seconds:g} s, per-message sink (baseline)']
        kept = sim[f'square wave {minutes:g} min, in memory (RSS baseline)']
        for label, target in ((f'square wave {seconds:g} s', '<= 2.4 s'),
                              (f'square wave {minutes:g} min', '<= 8 s'),
                              (f'square wave {minutes:g} min, adaptive', '<= 8 s')):
            r = sim[label]
            summary.add('io', f'simulate {label} (wall; ratio of CPU)', r['wall_s'], 's',
                        baseline=f'per-message sink {base["cpu_s"]:.2f} s CPU',
                        ratio=base['cpu_s'] / r['cpu_s'] if label == f'square wave '
                        f'{seconds:g} s' else None, target=target)
        for label in (f'square wave {seconds:g} s', f'square wave {minutes:g} min'):
            r = sim[label]
            summary.add('io', f'simulate {label} peak RSS (streamed)', r['peak_rss_mib'],
                        'MiB', baseline=f'in memory {kept["peak_rss_mib"]:.0f} MiB',
                        ratio=kept['peak_rss_mib'] / r['peak_rss_mib'],
                        target='<= 250 MB (10 min), flat in duration')
    data = figures.get('data')
    if isinstance(data, dict):
        base = data['import, per-message writer (baseline)']
        summary.add('io', f'import {csv_minutes:g}-min CSV (wall; ratio of CPU)',
                    data['import']['wall_s'], 's',
                    baseline=f'per-message writer {base["cpu_s"]:.2f} s CPU',
                    ratio=base['cpu_s'] / data['import']['cpu_s'], target='<= 3 s')
        cmp = data['compare (best of 2, next to the baseline)']
        numpy = data['import numpy (VM speed baseline, best of 2)']
        summary.add('io', f'compare {csv_minutes:g}-min bag vs CSV', cmp['wall_s'], 's',
                    baseline=f'import numpy {numpy["wall_s"]:.3f} s',
                    ratio=cmp['wall_s'] / numpy['wall_s'], target='<= 2 s')


def _print_processes(title: str, runs: dict[str, dict[str, float]], base_key: str) -> None:
    base = runs[base_key]
    print(f'\n{title} (fresh interpreter each)')
    print(f'{"run":50s} {"wall s":>7s} {"CPU s":>7s} {"peak RSS MiB":>13s} '
          f'{"x baseline (CPU)":>16s}')
    for label, r in runs.items():
        if 'wall_s' not in r:
            print(f'{label:50s} {r["value"]:.0f}')
            continue
        print(f'{label:50s} {r["wall_s"]:7.2f} {r["cpu_s"]:7.2f} {r["peak_rss_mib"]:13.0f} '
              f'{base["cpu_s"] / r["cpu_s"]:10.1f}')


def main() -> int:
    """Run the benchmark, print the tables, optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=120.0, help='recorded seconds')
    parser.add_argument('--long-minutes', type=float, default=10.0)
    parser.add_argument('--csv-minutes', type=float, default=10.0)
    parser.add_argument('--no-process', action='store_true',
                        help='only the in-process writers')
    parser.add_argument('--json', help='write the figures here')
    parser.add_argument('--only', choices=('data',),
                        help='run only this part (data: import and compare of the CSV)')
    args = parser.parse_args()
    figures: dict[str, object] = {}
    if args.only == 'data':
        figures['data'] = data_tools(args.csv_minutes)
        _print_processes(f'import and compare, {args.csv_minutes:g}-min 7-signal CSV',
                         figures['data'], 'import, per-message writer (baseline)')
        if args.json:
            Path(args.json).write_text(json.dumps(figures, indent=2))
        return 0
    if not args.no_process:
        # first, while this process is small: a child's peak RSS starts from its parent's
        figures['simulate'] = whole_process(args.seconds, args.long_minutes)
        figures['data'] = data_tools(args.csv_minutes)
    figures['per_tick'] = ticks = per_tick(args.seconds)
    print(f'integration of the {args.seconds:g} s square wave, one compiled call (CPU time)')
    for method, r in ticks.items():
        print(f'  {method:9s} {r["us_per_tick"]:6.2f} us/tick, '
              f'{r["steps_per_tick"]:.2f} steps/tick')
    figures['writers'] = w = in_process(args.seconds)
    print(f'bag writing, {w["messages"]} messages ({args.seconds:g} s of plant samples at '
          f'1 kHz); bulk and per-message bags identical: {w["identical_bytes"]}')
    print(f'{"writer (CPU time)":44s} {"s":>7s} {"msg/s":>11s} {"us/msg":>7s} '
          f'{"x baseline":>10s}')
    for label, key in (('per-message write_sample (baseline)', 'per_message'),
                       ('mcap library add_message, bytes prebuilt', 'mcap_library'),
                       ('bulk write_samples (numpy)', 'bulk')):
        s = w[f'{key}_s']
        print(f'{label:44s} {s:7.3f} {w[f"{key}_rate"]:11,.0f} {1e6 * s / w["messages"]:7.2f} '
              f'{w["per_message_s"] / s:10.1f}')
    if not args.no_process:
        _print_processes('hydrobench simulate, whole process', figures['simulate'],
                         f'square wave {args.seconds:g} s, per-message sink (baseline)')
        _print_processes(f'import and compare, {args.csv_minutes:g}-min 7-signal CSV',
                         figures['data'], 'import, per-message writer (baseline)')
    _summary(figures, args.seconds, args.long_minutes, args.csv_minutes)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
