"""``hydrobench info``: what ``ros2 bag info`` shows, also for bags whose writer did not finish."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from hydrobench.io.bag_import import bag_files
from hydrobench.io.mcap_records import MCAP_MAGIC, has_footer
from hydrobench.io.mcap_scan import McapScan
from hydrobench.io.measurement import NS, MeasurementError, is_bag_dir


@dataclass
class BagInfo:
    """What ``ros2 bag info`` shows: files, size, storage, time range, topics and counts."""

    path: str
    files: list[str]
    size: int
    storage: str
    start_ns: int | None
    end_ns: int | None
    messages: int
    topics: list[tuple[str, str, int, str]]
    notes: list[str] = field(default_factory=list)

    @property
    def duration_ns(self) -> int:
        """End minus start, ns (0 for an empty bag)."""
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        return {
            'path': self.path, 'files': self.files, 'size_bytes': self.size,
            'storage': self.storage, 'start_ns': self.start_ns, 'end_ns': self.end_ns,
            'duration_s': self.duration_ns / NS, 'messages': self.messages,
            'topics': [{'name': n, 'type': t, 'count': c, 'serialization_format': f}
                       for n, t, c, f in self.topics],
            'notes': self.notes,
        }

    def text(self) -> str:
        """The ``ros2 bag info`` style listing (times in UTC)."""
        def stamp(ns: int | None) -> str:
            if ns is None:
                return '-'
            sec, nsec = divmod(ns, NS)
            when = datetime.fromtimestamp(sec, tz=UTC).strftime('%b %d %Y %H:%M:%S')
            return f'{when}.{nsec:09d} UTC ({sec}.{nsec:09d})'

        size = float(self.size)
        unit = 'B'
        for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB'):
            if size < 1024 or unit == 'TiB':
                break
            size /= 1024
        width = max((len(n) for n, _, _, _ in self.topics), default=0)
        twidth = max((len(t) for _, t, _, _ in self.topics), default=0)
        lines = [
            f'Files:             {", ".join(self.files)}',
            f'Bag size:          {size:.1f} {unit}',
            f'Storage id:        {self.storage}',
            f'Duration:          {self.duration_ns / NS:.9f}s',
            f'Start:             {stamp(self.start_ns)}',
            f'End:               {stamp(self.end_ns)}',
            f'Messages:          {self.messages}',
        ]
        label = 'Topic information: '
        for k, (name, msgtype, cnt, fmt) in enumerate(self.topics):
            lines.append(f'{label if k == 0 else " " * len(label)}Topic: {name:<{width}} | '
                         f'Type: {msgtype:<{twidth}} | Count: {cnt} | '
                         f'Serialization Format: {fmt}')
        if not self.topics:
            lines.append(f'{label}none')
        lines += [f'Note:              {n}' for n in self.notes]
        return '\n'.join(lines)


@dataclass
class _Tally:
    """Message counts per (topic, type, encoding), time range and total, over the files."""

    counts: dict[tuple[str, str, str], int] = field(default_factory=dict)
    first: int | None = None
    last: int | None = None
    total: int = 0

    def add(self, key: tuple[str, str, str] | None, count: int, lo: int | None = None,
            hi: int | None = None) -> None:
        """Count ``count`` messages of ``key`` (if any) stamped between ``lo`` and ``hi`` ns."""
        if key is not None:
            self.counts[key] = self.counts.get(key, 0) + count
        if lo is not None:
            self.first = lo if self.first is None else min(self.first, lo)
        if hi is not None:
            self.last = hi if self.last is None else max(self.last, hi)

    def info(self, p: Path, files: list[Path], size: int, storage: str, notes: list[str]
             ) -> BagInfo:
        """The tally as a BagInfo."""
        topics = sorted((k[0], k[1], c, k[2]) for k, c in self.counts.items())
        return BagInfo(str(p), [f.name for f in files], size, storage, self.first, self.last,
                       self.total, topics, notes)


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Topics, types, counts and time range of a bag (directory, .mcap or .db3)."""
    p = Path(path)
    if not p.exists():
        raise MeasurementError(f'{p}: no such bag')
    if p.is_file() and p.suffix not in ('.mcap', '.db3'):
        with p.open('rb') as fobj:
            if fobj.read(8) != MCAP_MAGIC:
                raise MeasurementError(f'{p}: not a bag (neither a rosbag2 directory nor an '
                                       'MCAP file)')
    if p.is_dir() and not is_bag_dir(p):
        raise MeasurementError(f'{p}: not a bag (no metadata.yaml, .mcap or .db3)')
    files, meta, storage = bag_files(p)
    size = sum(f.stat().st_size for f in files)
    intact = storage != 'mcap' or all(has_footer(f) for f in files)
    notes: list[str] = []
    if meta is not None and intact:
        try:
            return _info_from_metadata(p, files, meta, size, storage)
        except (KeyError, TypeError, ValueError) as err:
            notes.append(f'metadata.yaml unreadable ({err}); counted from the data')
    if storage != 'mcap':
        raise MeasurementError(f'{p}: {storage} bag without readable metadata.yaml')
    if intact:
        summary = _info_from_summary(p, files, size)
        if summary is not None:
            if meta is None and p.is_dir():
                summary.notes.append('no metadata.yaml: taken from the MCAP summary')
            return summary
    if meta is None and p.is_dir():
        notes.append('no metadata.yaml (the writer did not finish?): counted from the intact '
                     'chunks; hydrobench.io.recover_bag rebuilds the bag')
    tally = _Tally()
    for f in files:
        scan = McapScan(f, [])
        scan.run(count=True)
        for cid, ch in scan.channels.items():
            tally.add((ch.topic, ch.msgtype, ch.encoding), scan.counts.get(cid, 0),
                      scan.first_ns.get(cid), scan.last_by_cid.get(cid))
        tally.total += scan.messages
        if scan.truncated:
            notes.append(scan.loss_report(meta, tally.total))
    return tally.info(p, files, size, storage, notes)


def _info_from_summary(p: Path, files: list[Path], size: int) -> BagInfo | None:
    """Info from the MCAP summary sections (statistics, channels), or None without one."""
    from mcap.reader import make_reader

    tally = _Tally()
    for f in files:
        scan = McapScan(f, [])
        try:
            with f.open('rb') as fobj:
                scan.size = os.fstat(fobj.fileno()).st_size
                scan.check_profile(fobj)
                fobj.seek(0)
                summary = make_reader(fobj).get_summary()
        except MeasurementError:
            raise
        except Exception:  # noqa: BLE001 - a bad summary: count from the data instead
            return None
        if summary is None or summary.statistics is None:
            return None
        stats = summary.statistics
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            tally.add((ch.topic, schema.name if schema else '', ch.message_encoding),
                      stats.channel_message_counts.get(cid, 0))
        if stats.message_count:
            tally.add(None, 0, stats.message_start_time, stats.message_end_time)
        tally.total += stats.message_count
    return tally.info(p, files, size, 'mcap', [])


def _info_from_metadata(p: Path, files: list[Path], meta: dict[str, Any], size: int,
                        storage: str) -> BagInfo:
    topics = []
    for entry in meta.get('topics_with_message_count') or []:
        tm = entry['topic_metadata']
        topics.append((tm['name'], tm['type'], int(entry['message_count']),
                       tm.get('serialization_format', 'cdr')))
    topics.sort()
    total = int(meta.get('message_count', sum(t[2] for t in topics)))
    start = int(meta['starting_time']['nanoseconds_since_epoch'])
    duration = int(meta['duration']['nanoseconds'])
    if total == 0:
        return BagInfo(str(p), [f.name for f in files], size, storage, None, None, 0, topics)
    return BagInfo(str(p), [f.name for f in files], size, storage, start, start + duration,
                   total, topics)
