"""MATLAB .mat files (v4/v5 through scipy.io, v7.3 through h5py): numeric leaves as columns."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.io.isolated import isolated
from hydrobench.io.measurement import MeasurementError, one_line
from hydrobench.io.table import Table, unit_hint


def read_mat(path: Path) -> Table:
    """Numeric variables of a .mat file (struct fields and cells flattened) as columns.

    scipy's and HDF5's readers run in a child process (:mod:`hydrobench.io.isolated`): a
    damaged file that crashes them is an error naming the file, not a dead process."""
    try:
        import h5py

        is_h5 = h5py.is_hdf5(path)
    except OSError:
        is_h5 = False
    if path.stat().st_size == 0:
        raise MeasurementError(f'{path}: the file is empty')
    reader = _mat73_leaves if is_h5 else _mat5_leaves
    kind = 'HDF5 (MATLAB v7.3)' if is_h5 else 'scipy.io MATLAB'

    def crashed(how: str) -> MeasurementError:
        return MeasurementError(f'{path}: not a readable MATLAB file: the {kind} reader '
                                f'crashed on it ({how}); the file is damaged')

    leaves, opaque = isolated(reader, path, error=crashed)
    names: list[str] = []
    columns: list[np.ndarray] = []
    for name, arr in leaves.items():
        if arr.ndim == 1:
            names.append(name)
            columns.append(arr.astype(np.float64, copy=False))
        elif arr.ndim == 2:
            mat = arr if arr.shape[0] >= arr.shape[1] else arr.T
            for j in range(mat.shape[1]):
                names.append(f'{name}(:,{j + 1})')
                columns.append(np.ascontiguousarray(mat[:, j], dtype=np.float64))
    if not names:
        raise MeasurementError(f'{path}: holds no numeric vectors or matrices')
    return Table(path=path, format='mat', names=names, columns=columns,
                  units=[unit_hint(n) for n in names], where=lambda row: f'sample {row + 1}',
                  opaque=opaque)


def _mat5_leaves(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The numeric leaves and the opaque objects of a v4/v5 file (scipy.io.loadmat)."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        data = scipy.io.loadmat(path, simplify_cells=True)
    except NotImplementedError as err:
        raise MeasurementError(f'{path}: {one_line(err)}') from err
    except (MatReadError, ValueError, TypeError, OSError, EOFError, IndexError, KeyError,
            AttributeError, struct.error, zlib.error, OverflowError, MemoryError,
            NameError) as err:  # NameError: scipy's UnboundLocalError on some damaged files
        raise MeasurementError(f'{path}: not a readable MATLAB file ({type(err).__name__}: '
                               f'{one_line(err)})') from err
    leaves: dict[str, np.ndarray] = {}
    opaque: dict[str, str] = {}
    for key, value in data.items():
        if not key.startswith('__'):
            _walk_mat5(key, value, leaves, opaque)
    return leaves, opaque


def _numeric(arr: np.ndarray) -> bool:
    return arr.dtype.kind in 'fiub'


def _walk_mat5(name: str, value: Any, leaves: dict[str, np.ndarray],
               opaque: dict[str, str]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _walk_mat5(f'{name}.{key}', item, leaves, opaque)
    elif (isinstance(value, np.ndarray) and value.dtype == object) or isinstance(value, list):
        items = list(np.asarray(value, dtype=object).ravel(order='F')) if isinstance(
            value, np.ndarray) else value
        for k, item in enumerate(items):
            part = f'({k + 1})' if isinstance(item, dict) else f'{{{k + 1}}}'
            _walk_mat5(f'{name}{part}', item, leaves, opaque)
    elif isinstance(value, np.ndarray) and _numeric(value):
        arr = np.squeeze(value)
        if arr.ndim in (1, 2) and arr.size > 1:
            leaves[name] = arr
    elif isinstance(value, int | float) and not isinstance(value, bool):
        return
    elif not isinstance(value, str | np.ndarray | bytes):
        opaque[name] = f'MATLAB object ({type(value).__name__})'


def _mat73_leaves(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The numeric leaves of a v7.3 (HDF5) file, and no opaque objects."""
    import h5py

    leaves: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, 'r') as h5:
            for key in h5:
                if not key.startswith('#'):
                    _walk_h5(h5, key, h5[key], leaves)
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as err:
        raise MeasurementError(f'{path}: not a readable MATLAB v7.3 (HDF5) file '
                               f'({one_line(err)})') from err
    return leaves, {}


def _matlab_class(obj: Any) -> str:
    cls = obj.attrs.get('MATLAB_class', b'')
    return cls.decode() if isinstance(cls, bytes) else str(cls)


def _walk_h5(h5: Any, name: str, obj: Any, leaves: dict[str, np.ndarray]) -> None:
    import h5py

    if isinstance(obj, h5py.Group):
        if _matlab_class(obj) in ('', 'struct'):
            for key in obj:
                _walk_h5(h5, f'{name}.{key}', obj[key], leaves)
        return
    if obj.attrs.get('MATLAB_empty', 0) or _matlab_class(obj) == 'char':
        return
    if h5py.check_dtype(ref=obj.dtype) is not None:
        refs = obj[()].T.ravel(order='F')
        parent, _, fld = name.rpartition('.')
        for k, ref in enumerate(refs):
            if not ref:
                continue
            label = f'{parent}({k + 1}).{fld}' if parent else f'{name}{{{k + 1}}}'
            _walk_h5(h5, label, h5[ref], leaves)
        return
    arr = obj[()]
    if isinstance(arr, np.ndarray) and _numeric(arr):
        arr = np.squeeze(arr.T)
        if arr.ndim in (1, 2) and arr.size > 1:
            leaves[name] = arr
