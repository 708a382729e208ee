"""The bag scan trusts an MCAP chunk's message indexes only as far as the records agree."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from hydrobench.io import BagWriter, topics
from hydrobench.io.measurements import read_measurement


def _swap_indexes(mcap: Path, chunk: int) -> None:
    """Swap the channel ids of the first two message index records after chunk ``chunk``
    (0-based; each index then lists the other channel's messages as its own)."""
    data = bytearray(mcap.read_bytes())
    pos, chunks, found = 8, 0, []
    while pos + 9 <= len(data) and len(found) < 2:
        op, length = struct.unpack_from('<BQ', data, pos)
        if op == 0x06:
            chunks += 1
        elif op == 0x07 and chunks == chunk + 1:
            found.append(pos + 9)
        pos += 9 + length
    assert len(found) == 2
    a, b = (struct.unpack_from('<H', data, p)[0] for p in found)
    assert a != b
    struct.pack_into('<H', data, found[0], b)
    struct.pack_into('<H', data, found[1], a)
    mcap.write_bytes(bytes(data))


def test_indexes_that_swap_two_channels_still_give_each_its_own_values(tmp_path: Path
                                                                        ) -> None:
    """A chunk of only messages whose message indexes name the wrong channels (lengths
    and offsets right) is read record by record: every signal keeps its own values and
    times. (The first chunk also holds the schemas and channels.)"""
    bag = tmp_path / 'bag'
    n = 3000
    with BagWriter(bag, chunk_size=16 * 1024) as w:
        for k in range(n):
            w.write_float64(topics.VALVE_COMMAND.name, k * 1_000_000, float(k))
            w.write_float64(topics.VALVE_SPOOL.name, k * 1_000_000, -0.5 * k)
    before = read_measurement(bag)
    _swap_indexes(bag / 'bag.mcap', 1)
    after = read_measurement(bag)
    t = np.arange(n) * 1e-3
    for run in (before, after):
        np.testing.assert_array_equal(run.signals['command'].values, np.arange(n, dtype=float))
        np.testing.assert_array_equal(run.signals['spool'].values, -0.5 * np.arange(n))
        np.testing.assert_allclose(run.signals['command'].times, t, rtol=0, atol=1e-12)
