"""The command line imports only what a verb uses: its own group's module, and nothing
heavy for ``--help``."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from importlib import import_module
from pathlib import Path

import pytest

from hydrobench.cli.main import VERB_GROUPS
from hydrobench.io.topics import TOPICS
from hydrobench.io.typestore import TYPESTORE

SCENARIO = Path(__file__).resolve().parents[1] / 'config' / 'scenarios' / 'open_loop_step.yaml'


@pytest.mark.parametrize('group', sorted(VERB_GROUPS))
def test_verb_table_matches_what_each_group_registers(group: str) -> None:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    import_module(f'hydrobench.cli.{group}').register(sub)
    assert tuple(sub.choices) == VERB_GROUPS[group]


def _loaded_after(code: str, env: dict[str, str] | None = None) -> set[str]:
    probe = (f'import sys\n{code}\n'
             'print(" ".join(sorted(m for m in sys.modules)))')
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         check=True, env=env).stdout
    return set(out.split())


def test_help_lists_every_verb_without_heavy_imports() -> None:
    done = subprocess.run([sys.executable, '-m', 'hydrobench', '--help'], capture_output=True,
                          text=True, check=True)
    for verbs in VERB_GROUPS.values():
        for verb in verbs:
            assert verb in done.stdout
    loaded = _loaded_after('from hydrobench.cli.main import build_parser; build_parser([])')
    for heavy in ('numpy', 'scipy', 'numba', 'yaml', 'rclpy', 'matplotlib', 'rosbags'):
        assert heavy not in loaded


def test_a_verb_imports_only_its_group() -> None:
    loaded = _loaded_after("from hydrobench.cli.main import build_parser\n"
                           "build_parser(['info', 'some.bag'])")
    groups = {m.removeprefix('hydrobench.cli.') for m in loaded
              if m.startswith('hydrobench.cli.')}
    assert groups <= {'main', 'data', 'output'}
    assert 'data' in groups
    loaded = _loaded_after("from hydrobench.cli.main import build_parser\n"
                           "build_parser(['simulate', 'x.yaml', '-o', 'b'])")
    assert not {m for m in loaded if m.startswith('hydrobench.cli.') and m != 'hydrobench.cli.main'}


def _simulate_loads(bag: Path, env: dict[str, str]) -> set[str]:
    return _loaded_after(
        'from hydrobench.cli.main import main\n'
        f'assert main(["simulate", {str(SCENARIO)!r}, "-o", {str(bag)!r}, "--quiet"]) == 0',
        env)


def test_simulate_imports_only_what_the_run_uses(tmp_path) -> None:
    """A whole ``simulate`` (bag written) loads no test circuit (scipy.integrate), no bag
    reader (rosbags' reader and typestores), no plotting, no ROS and no other verb group;
    once the bench's rest state is cached, no root finder (scipy.optimize) either, and the
    bag is the same byte for byte."""
    from hydrobench.model._jit import cache_dir

    cache = tmp_path / 'cache'  # a private cache, sharing only the compiled kernels
    cache.mkdir()
    cache_dir().mkdir(parents=True, exist_ok=True)
    (cache / cache_dir().name).symlink_to(cache_dir(), target_is_directory=True)
    env = {**os.environ, 'HYDROBENCH_CACHE_DIR': str(cache)}
    first = _simulate_loads(tmp_path / 'first' / 'bag', env)  # also keeps the definitions
    assert 'scipy.optimize' in first
    assert len(list((cache / 'rest').glob('*.bin'))) == 1
    bag = tmp_path / 'bag'
    loaded = _simulate_loads(bag, env)
    assert (bag / 'metadata.yaml').is_file()
    assert (bag / 'bag.mcap').read_bytes() == (tmp_path / 'first' / 'bag' / 'bag.mcap').read_bytes()
    assert 'hydrobench.simulation.runs' in loaded and 'hydrobench.io.bag_writer' in loaded
    for unused in ('scipy.integrate', 'hydrobench.io.bag_reader',
                   'rosbags.highlevel', 'matplotlib', 'rclpy', 'hydrobench.analysis',
                   'hydrobench.nodes', 'pandas', 'rosbags.typesys.stores', 'scipy.optimize'):
        assert not {m for m in loaded if m == unused or m.startswith(unused + '.')}, unused
    assert not {m for m in loaded if m.startswith('hydrobench.circuits.')}
    assert not {m for m in loaded if m.startswith('hydrobench.cli.')} - {'hydrobench.cli.main'}


def test_a_placed_component_loads_its_spec_without_the_integrators() -> None:
    """Reading a component's spec (as a bench with a placed relief valve does) imports its
    test circuit's module but neither scipy.integrate nor the circuits' compiled stepper."""
    loaded = _loaded_after('from hydrobench.config.components import component_spec\n'
                           'assert component_spec("relief_spool")[2]')
    assert 'hydrobench.circuits.relief_valve' in loaded
    assert 'hydrobench.circuits.accumulator' not in loaded
    assert not {m for m in loaded if m.startswith('scipy.integrate')}


def test_loading_a_scenario_imports_no_compiler() -> None:
    """`hydrobench run` loads the scenario to plan the graph before it starts the nodes:
    that load needs neither numba nor scipy."""
    scenario = Path(__file__).parents[1] / 'config' / 'scenarios' / 'position_servo.yaml'
    loaded = _loaded_after('from hydrobench.config.scenario import load_scenario\n'
                           f'assert load_scenario({str(scenario)!r}).closed_loop')
    assert 'hydrobench.config.bench' in loaded
    assert 'numba' not in loaded and not {m for m in loaded if m.startswith('scipy')}


_DEFINITIONS = ('import json, sys\nfrom hydrobench.io.topics import TOPICS\n'
                'from hydrobench.io.typestore import is_known, msgdef\n'
                'assert all(is_known(t.msgtype) for t in TOPICS.values())\n'
                'found = {t.msgtype: msgdef(t.msgtype) for t in TOPICS.values()}\n'
                'built = "rosbags.typesys.stores.ros2_kilted" in sys.modules\n'
                'assert not is_known("hydrobench_msgs/msg/Nothing")\n'
                'print(json.dumps(found))\nprint(built)\n')


def _definitions(env: dict[str, str]) -> tuple[dict[str, list[str]], bool]:
    """(msgtype -> [text, RIHS01] as a fresh process reads them, whether it built the store)."""
    probe = _DEFINITIONS
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         check=True, env=env).stdout.splitlines()
    return json.loads(out[-2]), out[-1] == 'True'


def test_the_writers_message_definitions_come_from_disk_once_known(tmp_path) -> None:
    """The first process builds rosbags' Kilted store and keeps the bench's definitions; the
    next reads them without building the store; a corrupt file is rebuilt. Each time the
    definitions are the store's own."""
    expected = {t.msgtype: [TYPESTORE.generate_msgdef(t.msgtype, ros_version=2)[0],
                            TYPESTORE.hash_rihs01(t.msgtype)] for t in TOPICS.values()}
    env = {**os.environ, 'HYDROBENCH_CACHE_DIR': str(tmp_path)}
    first, built = _definitions(env)
    assert first == expected and built
    (kept,) = tmp_path.glob('msgdefs-*.json')
    second, built = _definitions(env)
    assert second == expected and not built
    kept.write_text('{"sensor_msgs/msg/JointState": ["truncated', encoding='utf-8')
    third, built = _definitions(env)
    assert third == expected and built
    assert json.loads(kept.read_text(encoding='utf-8')) == expected


def test_one_missing_definition_brings_every_bench_type(tmp_path) -> None:
    """Asking for one type on an empty cache keeps every bench topic's type, as the store
    defines it, so a later writer of any bench topic does not build the store again."""
    env = {**os.environ, 'HYDROBENCH_CACHE_DIR': str(tmp_path)}
    subprocess.run([sys.executable, '-c', 'from hydrobench.io.typestore import msgdef\n'
                    'msgdef("sensor_msgs/msg/JointState")'], check=True, env=env)
    (kept,) = tmp_path.glob('msgdefs-*.json')
    assert json.loads(kept.read_text(encoding='utf-8')) == {
        t.msgtype: [TYPESTORE.generate_msgdef(t.msgtype, ros_version=2)[0],
                    TYPESTORE.hash_rihs01(t.msgtype)] for t in TOPICS.values()}


def test_the_model_imports_without_numba_until_a_kernel_runs() -> None:
    """Importing the model, the solver and a test circuit makes no numba dispatcher; the
    first call of a kernel from Python does, for every kernel, and rebinds the modules'
    names, so a compiled caller (turbulent_flow calls smooth_step) calls compiled code."""
    loaded = _loaded_after('import hydrobench.model.bench, hydrobench.solver.rosenbrock, '
                           'hydrobench.circuits.relief_valve')
    assert 'numba' not in loaded
    probe = ('import sys, math\n'
             'from hydrobench.model import orifice\n'
             'from hydrobench.model.orifice import turbulent_flow\n'
             'assert "numba" not in sys.modules\n'
             'q = turbulent_flow(2e-7, 4e4, 1e5)\n'
             'from numba.core.registry import CPUDispatcher\n'
             'assert isinstance(orifice.turbulent_flow, CPUDispatcher)\n'
             'assert isinstance(orifice.smooth_step, CPUDispatcher)\n'
             'print(repr(q))')
    out = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                         check=True).stdout
    # Eq. 2.14 at xi = (4e4 + 1e5) / 2e5 = 0.7: -1 + 2 * 0.49 * 1.6 = 0.568; times sqrt(4e4)
    assert float(out) == pytest.approx(2e-7 * 0.568 * 200.0, rel=1e-12)


def test_only_the_command_itself_freezes_the_collector(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """main() as the process's command (argv None) freezes what is left before Python's
    shutdown; main(argv) called from other code leaves the collector alone."""
    import gc

    from hydrobench.cli.main import main

    missing = str(tmp_path / 'missing.bag')
    before = gc.get_freeze_count()
    assert main(['info', missing]) == 2
    assert gc.get_freeze_count() == before
    monkeypatch.setattr(sys, 'argv', ['hydrobench', 'info', missing])
    try:
        assert main() == 2
        assert gc.get_freeze_count() > before
    finally:
        gc.unfreeze()


_TUNING = ('import gc, os, sys\n'
           'sys.argv = ["hydrobench", *sys.argv[1:]]\n'
           'import hydrobench.cli.main as cli\n'
           'tune = cli.tune_process\n'
           'seen = []\n'
           'def probe(verb):\n'
           '    seen.append("numpy" in sys.modules)\n'
           '    tune(verb)\n'
           'cli.tune_process = probe\n'
           'cli.main()\n'
           'print(seen, list(gc.get_threshold()), os.environ.get("OPENBLAS_THREAD_TIMEOUT"))\n')


def _tuned(args: list[str], env: dict[str, str]) -> str:
    """What a ``hydrobench ARGS`` process reports of its set-up: [numpy loaded when it was
    tuned], its collector's thresholds, OPENBLAS_THREAD_TIMEOUT."""
    return subprocess.run([sys.executable, '-c', _TUNING, *args], capture_output=True,
                          text=True, env=env).stdout.strip().splitlines()[-1]


def test_a_one_shot_verb_tunes_its_process_before_numpy_loads(tmp_path: Path) -> None:
    """simulate, import, compare and info raise the collector's thresholds and let idle
    OpenBLAS threads sleep at once, before numpy is imported; a timeout the user set is
    kept. A graph's verbs (its nodes, real time) keep Python's collector but let the
    BLAS threads sleep too; other verbs are left as they are."""
    env = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_THREAD_TIMEOUT'}
    bag = tmp_path / 'bag'
    assert _tuned(['simulate', str(SCENARIO), '-o', str(bag), '--quiet'], env) == \
        '[False] [100000, 20, 20] 4'
    assert (bag / 'bag.mcap').is_file()
    assert _tuned(['info', str(tmp_path / 'missing')], {**env, 'OPENBLAS_THREAD_TIMEOUT': '9'}
                  ) == '[False] [100000, 20, 20] 9'
    assert _tuned(['natural-frequency', str(tmp_path / 'missing')], env) == \
        '[False] [700, 10, 10] None'
    assert _tuned(['run', str(tmp_path / 'missing'), '-o', str(bag)], env) == \
        '[False] [700, 10, 10] 4'
