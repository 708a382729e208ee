"""Packaging of hydrobench: an ament_python package for colcon that also installs with pip."""

from __future__ import annotations

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'hydrobench'
HERE = Path(__file__).resolve().parent


def _files(pattern: str) -> list[str]:
    """Files matching ``pattern`` relative to this directory, sorted; [] if none."""
    return sorted(str(Path(p).relative_to(HERE)) for p in glob(str(HERE / pattern)))


def _data_files() -> list[tuple[str, list[str]]]:
    """ament index marker, manifest, configs and launch files; empty groups are left out."""
    groups = [
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', _files('config/*.yaml')),
        (f'share/{PACKAGE}/config/scenarios', _files('config/scenarios/*.yaml')),
        (f'share/{PACKAGE}/config/components', _files('config/components/*.yaml')),
        (f'share/{PACKAGE}/config/layouts', _files('config/layouts/*')),
        (f'share/{PACKAGE}/launch', _files('launch/*.py')),
    ]
    return [(dest, files) for dest, files in groups if files]


setup(
    name=PACKAGE,
    version='0.1.0',
    description='ROS 2 emulation of a hydraulic test bench (plant, signals, control, recording)',
    license='Apache-2.0',
    python_requires='>=3.11',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={PACKAGE: ['py.typed', '**/*.yaml']},
    data_files=_data_files(),
    install_requires=[
        'foxglove-sdk',
        'h5py',
        'matplotlib',
        'mcap',
        'mcap-ros2-support',
        'numba',
        'numpy',
        'PyYAML',
        'rosbags',
        'scipy',
    ],
    zip_safe=False,
    entry_points={
        'console_scripts': [
            'hydrobench = hydrobench.cli.main:main',
            'plant = hydrobench.nodes.plant:main',
            'signal = hydrobench.nodes.signal:main',
            'controller = hydrobench.nodes.controller:main',
            'recorder = hydrobench.nodes.recorder:main',
        ],
    },
)
