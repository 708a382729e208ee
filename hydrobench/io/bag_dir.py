"""Room for a bag directory: the one check before any writer replaces a bag."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from hydrobench.io.errors import BagError


def prepare_bag_dir(path: str | os.PathLike[str], overwrite: bool = False) -> Path:
    """Make room for a bag directory at ``path`` and return it as a Path.

    An existing path is refused unless ``overwrite``; even then only a bag (a directory with
    ``metadata.yaml`` or an ``.mcap`` file, or an empty one) is ever removed.
    """
    out = Path(path)
    if out.exists():
        if not overwrite:
            raise BagError(f'{out} exists; remove it or pass --overwrite')
        is_bag = out.is_dir() and ((out / 'metadata.yaml').exists() or any(out.glob('*.mcap')))
        if not is_bag and (not out.is_dir() or any(out.iterdir())):
            raise BagError(f'{out} exists and is not a bag; not overwriting it')
        shutil.rmtree(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    return out
