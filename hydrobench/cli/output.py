"""Output of the analysis verbs: a table on a terminal, one JSON document with ``--json``,
nothing but errors with ``--quiet``; progress lines on stderr when it is a terminal."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any


def tty(args: argparse.Namespace) -> bool:
    """Progress goes to stderr only when it is a terminal and not ``--quiet``."""
    return not args.quiet and sys.stderr.isatty()


def status_writer(args: argparse.Namespace) -> Callable[[str], None] | None:
    """A line writer to stderr on a terminal (None when quiet or piped)."""
    if not tty(args):
        return None

    def write(text: str) -> None:
        sys.stderr.write(f"\r\033[K{text}")
        sys.stderr.flush()

    return write


def counter(args: argparse.Namespace, what: str) -> Callable[[int, int], None] | None:
    """A ``(done, total)`` progress writer to stderr on a terminal (None otherwise)."""
    write = status_writer(args)
    if write is None:
        return None

    def show(done: int, total: int) -> None:
        write(f"{what}: {done}/{total}")
        if done >= total:
            sys.stderr.write("\n")

    return show


def end_status(args: argparse.Namespace) -> None:
    """Clear the progress line."""
    if tty(args):
        sys.stderr.write("\r\033[K")
        sys.stderr.flush()


def clean(value: Any) -> Any:
    """JSON-ready: numpy to Python, NaN/inf to None."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return clean(value.tolist())
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Print ``data`` as JSON with ``--json``, else ``text`` unless ``--quiet``."""
    if args.json:
        print(json.dumps(clean(data)))
    elif not args.quiet:
        print(text)


def fmt(value: Any, digits: int = 4) -> str:
    """A table cell: ``digits`` significant digits, '-' for None or non-finite."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def table(header: list[str], rows: list[list[Any]]) -> str:
    """A plain-text table, first column left-aligned, the others right-aligned."""
    cells = [header] + [[fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
