"""Packaging: colcon builds an ament_python package; pip puts the scripts in bin/."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ('hydrobench', 'plant', 'signal', 'controller', 'recorder')
BIN_DIR = Path(sys.executable).parent
"""The running environment's bin/ (not resolved: a venv's python is a symlink)."""


def _copy_repo(dest: Path) -> Path:
    """Copy the checkout without build products, so builds do not litter it."""
    ignore = shutil.ignore_patterns(
        '.git', '.venv', 'build', 'install', 'log', 'bags', '__pycache__', '*.egg-info',
        '.pytest_cache', '.ruff_cache',
    )  # fmt: skip
    shutil.copytree(REPO, dest, ignore=ignore)
    return dest


def _run(cmd: list[str], cwd: Path, env: dict[str, str]) -> None:
    result = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f'{cmd} failed:\n{result.stdout}\n{result.stderr}'


def test_package_xml() -> None:
    root = ET.parse(REPO / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'hydrobench'
    assert root.findtext('version') == '0.1.0'
    assert root.findtext('license') == 'Apache-2.0'
    assert root.findtext('export/build_type') == 'ament_python'
    assert {e.text for e in root.iter('exec_depend')} >= {'rclpy', 'sensor_msgs', 'std_msgs'}
    assert (REPO / 'resource' / 'hydrobench').is_file()


@pytest.mark.slow
def test_colcon_build_installs_ros_executables(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, ros_env: dict[str, str]
) -> None:
    colcon = shutil.which('colcon', path=str(BIN_DIR))
    assert colcon, f'colcon is not installed next to {sys.executable}'
    src = _copy_repo(tmp_path / 'src' / 'hydrobench')
    env = {k: v for k, v in os.environ.items() if k not in ('AMENT_PREFIX_PATH', 'PYTHONPATH')}
    env['COLCON_HOME'] = str(tmp_path / 'colcon_home')
    _run(
        [
            colcon, '--log-base', str(tmp_path / 'log'), 'build',
            '--base-paths', str(src),
            '--build-base', str(tmp_path / 'build'),
            '--install-base', str(tmp_path / 'install'),
        ],
        tmp_path,
        env,
    )  # fmt: skip

    prefix = tmp_path / 'install' / 'hydrobench'
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert Path(get_package_prefix('hydrobench')) == prefix
    share = Path(get_package_share_directory('hydrobench'))
    assert (share / 'package.xml').is_file()
    for config in [*REPO.glob('config/*.yaml'), *REPO.glob('config/scenarios/*.yaml')]:
        assert (share / config.relative_to(REPO)).is_file(), f'{config.name} not installed'
    for exe in EXECUTABLES:
        path = prefix / 'lib' / 'hydrobench' / exe
        assert path.is_file(), f'{path} missing'
        assert os.access(path, os.X_OK), f'{path} not executable'
        assert not (prefix / 'bin' / exe).exists()
    site = prefix / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}'
    assert list(site.glob('site-packages/hydrobench-0.1.0*-info'))
    for module in ('io/bag.py', 'model/bench.py', 'solver/rosenbrock.py', 'cli/main.py'):
        assert (site / 'site-packages' / 'hydrobench' / module).is_file(), module
    _start_installed(tmp_path, prefix, {**env, **ros_env})


SHORT_STEP = '''\
description: a short step, run from the colcon install
bench: {bench}
circuit: open_loop
duration: 0.5 s
stimulus: {{kind: steps, initial: 0 V, steps: [[0.1 s, 3 V]]}}
'''


def _start_installed(tmp_path: Path, prefix: Path, env: dict[str, str]) -> None:
    """What `ros2 run hydrobench <exe>` does: source the install, resolve the executable
    through the ament index and start it: a missing scenario must end in one clear line,
    exit 2, from the installed copy of the package; the installed plant runs a scenario
    on its own, and the installed `hydrobench run` runs the whole graph into a bag."""
    scenario = tmp_path / 'short_step.yaml'
    scenario.write_text(SHORT_STEP.format(bench=REPO / 'config' / 'bench.yaml'))
    resolver = ("import sys; from ament_index_python.packages import get_package_prefix; "
                "print(get_package_prefix('hydrobench') + '/lib/hydrobench/' + sys.argv[1])")
    where = "import hydrobench, sys; sys.stdout.write(hydrobench.__file__)"
    script = f'''
set -e
source {tmp_path}/install/setup.bash
resolve() {{
  {sys.executable} -c "{resolver}" "$1"
}}
{sys.executable} -c "{where}" > {tmp_path}/where
"$(resolve hydrobench)" --help > /dev/null
for exe in plant signal controller recorder; do
  set +e
  "$(resolve $exe)" --ros-args -p scenario:={tmp_path}/missing.yaml > {tmp_path}/$exe.out 2>&1
  echo $? > {tmp_path}/$exe.rc
  set -e
done
"$(resolve plant)" --ros-args -p scenario:={scenario} -p expect_subscribers:=0 \\
  -p expect_command_publishers:=0 > {tmp_path}/plant_run.out 2>&1
"$(resolve hydrobench)" run {scenario} -o {tmp_path}/bag --lockstep > {tmp_path}/run.out 2>&1
'''
    done = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (tmp_path / 'where').read_text().startswith(str(prefix)), 'not the installed copy'
    for exe in ('plant', 'signal', 'controller', 'recorder'):
        output = (tmp_path / f'{exe}.out').read_text()
        assert (tmp_path / f'{exe}.rc').read_text().strip() == '2', f'{exe}: {output}'
        assert 'missing.yaml' in output and 'Traceback' not in output, output
    assert 'scenario done at tick 500' in (tmp_path / 'plant_run.out').read_text()
    from hydrobench.io.bag import read_series

    t, position = read_series(tmp_path / 'bag', '/bench/cylinder/joint_state', 'position')
    assert len(t) == 501 and t[-1] == pytest.approx(0.5)
    assert position[-1] > position[0]  # the 3 V step drove the piston out


def test_pip_editable_install_puts_scripts_in_bin(tmp_path: Path) -> None:
    """setup.cfg's script_dir/install_scripts (for colcon) must not redirect pip's scripts."""
    if importlib.util.find_spec('setuptools.command.bdist_wheel') is None:
        pytest.skip('offline editable build needs setuptools >= 70.1 (see requirements-dev)')
    src = _copy_repo(tmp_path / 'hydrobench')
    prefix = tmp_path / 'prefix'
    env = {**os.environ, 'PIP_DISABLE_PIP_VERSION_CHECK': '1'}
    _run(
        [
            sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps', '--ignore-installed',
            '--no-build-isolation', '--no-index', '--prefix', str(prefix), '-e', str(src),
        ],
        tmp_path,
        env,
    )  # fmt: skip
    for exe in EXECUTABLES:
        assert (prefix / 'bin' / exe).is_file(), f'pip did not put {exe} in bin/'
    assert not (prefix / 'lib' / 'hydrobench').exists()
