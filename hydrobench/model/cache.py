"""Where hydrobench keeps what it can rebuild: compiled kernels, message definitions, rest
states.

:func:`load_entry` and :func:`store_entry` keep small binary results keyed by the bytes
of everything they depend on. An entry holds its key's hash and a checksum, so a
truncated, corrupt or colliding file reads as missing (and is recomputed); an unwritable
cache directory only means nothing is kept.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import os
import shutil
import struct
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

_MAGIC = b"hydrobench-entry-1\n"
_DIGEST = 32
KEEP = 2000
"""Entries kept of each kind: the oldest beyond are removed now and then (a fit keeps one
rest state per parameter set it tries)."""


def cache_root() -> Path:
    """``$HYDROBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/hydrobench`` (``~/.cache/hydrobench``)."""
    return Path(os.environ.get("HYDROBENCH_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hydrobench"))


def release_file(package: str, name: str = "version.py") -> bytes:
    """The bytes of the file ``name`` beside an installed ``package``'s ``__init__`` (its
    release, e.g. scipy's version.py or numba's _version.py), read without importing the
    package; empty if it is not installed or has no such file. Part of cache keys."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.origin:
        return b""
    try:
        return Path(spec.origin).with_name(name).read_bytes()
    except OSError:
        return b""


def make_key(parts: Iterable[bytes]) -> bytes:
    """One key of ``parts``, each length-prefixed, so that no two lists of parts give the
    same bytes."""
    return b"".join(struct.pack("<Q", len(part)) + part for part in parts)


def entry_path(kind: str, key: bytes) -> Path:
    """The file of the entry ``key`` of the cache ``kind`` (a folder below :func:`cache_root`)."""
    return cache_root() / kind / f"{hashlib.sha256(key).hexdigest()[:40]}.bin"


def _checksum(key: bytes, payload: bytes) -> bytes:
    return hashlib.sha256(hashlib.sha256(key).digest() + payload).digest()


def load_entry(kind: str, key: bytes) -> bytes | None:
    """The payload kept under ``key``, or None if there is none or it does not check out."""
    try:
        data = entry_path(kind, key).read_bytes()
    except OSError:
        return None
    if len(data) < len(_MAGIC) + _DIGEST or not data.startswith(_MAGIC):
        return None
    payload, digest = data[len(_MAGIC):-_DIGEST], data[-_DIGEST:]
    return payload if digest == _checksum(key, payload) else None


def store_entry(kind: str, key: bytes, payload: bytes) -> None:
    """Keep ``payload`` under ``key`` (written whole, then renamed); silent if not writable."""
    path = entry_path(kind, key)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError:
        return
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(_MAGIC + payload + _checksum(key, payload))
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        return
    if hashlib.sha256(key).digest()[-1] < 8:  # one new key in 32 checks the folder
        prune(kind, KEEP)


def prune(kind: str, keep: int) -> None:
    """Remove all but the ``keep`` most recently written entries of ``kind``; silent on
    errors (another process may be pruning too)."""
    folder = cache_root() / kind
    try:
        found = [(entry.stat().st_mtime_ns, entry) for entry in folder.glob("*.bin")]
    except OSError:
        return
    found.sort(key=lambda item: item[0], reverse=True)
    for _, entry in found[keep:]:
        with contextlib.suppress(OSError):
            entry.unlink()


STALE_S = 7 * 86400.0
"""A compiled-code folder of another source version unused this long (s) may be removed."""


def prune_folders(prefix: str, current: Path, keep: int = 3, stale_s: float = STALE_S) -> None:
    """Remove the folders ``prefix*`` of the cache (compiled code of older source versions)
    beyond the ``keep`` most recently modified besides ``current``, and only those not
    modified for ``stale_s`` s (another checkout may still use one); silent on errors."""
    try:
        found = [(folder.stat().st_mtime, folder) for folder in cache_root().glob(prefix + "*")
                 if folder.is_dir() and folder != current]
    except OSError:
        return
    found.sort(key=lambda item: item[0], reverse=True)
    now = time.time()
    for modified, folder in found[keep:]:
        if now - modified > stale_s:
            shutil.rmtree(folder, ignore_errors=True)
