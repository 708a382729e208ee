"""A ``MeasuredRun`` written as a bench bag."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from hydrobench.io import topics as T
from hydrobench.io.mapping import SIGNALS
from hydrobench.io.mcap_scan import JOINT_ARRAYS
from hydrobench.io.measurement import NS, MeasuredRun, MeasurementError
from hydrobench.model.errors import HydrobenchError

if TYPE_CHECKING:
    from hydrobench.io.cdr_records import Column


def write_bag(run: MeasuredRun, out: str | os.PathLike[str], *,
              custom_data: dict[str, str] | None = None, window: float = 16.0) -> int:
    """Write ``run`` as a bench bag (messages in time order); return the message count.

    Pressures go to FluidPressure (absolute Pa), joint quantities to one JointState per
    instant when they share their times, everything else to Float64. The messages are
    serialised in bulk, ``window`` seconds of the recording at a time (bounds memory).
    """
    from hydrobench.io.bag_writer import BagWriter
    from hydrobench.io.cdr_records import Column

    columns = run_columns(run)
    try:
        bag = BagWriter(out, custom_data=custom_data)
    except HydrobenchError as err:
        raise MeasurementError(str(err)) from err
    count = 0
    with bag:
        start = min(int(c.t_ns[0]) for c in columns if len(c.t_ns))
        end = max(int(c.t_ns[-1]) for c in columns if len(c.t_ns))
        step = max(1, int(window * NS))
        cursors = [0] * len(columns)
        edge = start
        while edge <= end:
            edge += step
            part = []
            for k, c in enumerate(columns):
                i0 = cursors[k]
                i1 = int(np.searchsorted(c.t_ns, edge, side='left')) if edge <= end else len(
                    c.t_ns)
                cursors[k] = i1
                part.append(Column(c.topic, c.msgtype, c.t_ns[i0:i1], tuple(
                    None if v is None else v[i0:i1] for v in c.values), c.names))
            count += bag.write_block(part)
    return count


def run_columns(run: MeasuredRun) -> list[Column]:
    """The messages of ``run`` as bag columns, in the order ``write_bag`` writes ties:
    each signal by its mapping order, then the JointState groups."""
    from hydrobench.io.cdr_records import Column
    from hydrobench.io.samples import JOINT_NAMES

    for name, s in run.signals.items():
        if len(s) and s.times[0] + run.origin_ns / NS < 0:
            raise MeasurementError(
                f'{run.path}: {name} starts at {s.times[0]:g} s; a bag cannot hold negative '
                'times: set time.offset (or time.start_at_zero: true) in the mapping')
        if not np.isfinite(s.values).all():
            bad = int(np.flatnonzero(~np.isfinite(s.values))[0])
            raise MeasurementError(f'{run.path}: {name} is not finite at t = {s.times[bad]:g} s')
    joint_topic = T.JOINT_STATE_TOPICS[run.actuator].name
    joint_name = JOINT_NAMES[run.actuator]
    joints = [n for n in JOINT_ARRAYS if n in run.signals]
    groups: list[list[str]] = []
    for n in joints:
        for g in groups:
            if np.array_equal(run.signals[g[0]].times, run.signals[n].times):
                g.append(n)
                break
        else:
            groups.append([n])
    t_ns_of: dict[str, np.ndarray] = {}
    by_id: dict[int, np.ndarray] = {}
    for name, s in run.signals.items():
        if id(s.times) not in by_id:
            by_id[id(s.times)] = run.origin_ns + np.round(s.times * NS).astype(np.int64)
        t_ns_of[name] = by_id[id(s.times)]
    columns: list[Column] = []
    for name, s in run.signals.items():
        if name in joints:
            continue
        sig = SIGNALS[name]
        make = Column.fluid_pressure if sig.is_pressure else Column.float64
        columns.append(make(sig.topic_for(run.actuator), t_ns_of[name], s.values))
    for g in groups:
        arrays = [run.signals[n].values if n in g else None for n in JOINT_ARRAYS]
        columns.append(Column.joint_state(joint_topic, t_ns_of[g[0]], [joint_name], *arrays))
    if not columns:
        raise MeasurementError(f'{run.path}: no signals to write')
    return columns
