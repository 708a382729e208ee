"""A ``MeasuredRun`` written as a bench bag."""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from hydrobench.io import topics as T
from hydrobench.io.mapping import SIGNALS
from hydrobench.io.mcap_scan import JOINT_ARRAYS
from hydrobench.io.measurement import NS, MeasuredRun, MeasurementError
from hydrobench.model.errors import HydrobenchError


def write_bag(run: MeasuredRun, out: str | os.PathLike[str], *,
              custom_data: dict[str, str] | None = None, window: float = 1.0) -> int:
    """Write ``run`` as a bench bag (messages in time order); return the message count.

    Pressures go to FluidPressure (absolute Pa), joint quantities to one JointState per
    instant when they share their times, everything else to Float64.
    """
    from hydrobench.io.bag_writer import BagWriter
    from hydrobench.io.samples import JOINT_NAMES

    streams: list[tuple[np.ndarray, Callable[[Any], Callable[[int, int], None]], Any]] = []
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
    count = 0
    empty = np.empty(0)

    def scalar(topic: str, writer: Callable[[str, int, float], None]) -> Callable[..., Any]:
        def bind(vals: list[float]) -> Callable[[int, int], None]:
            return lambda t, i: writer(topic, t, vals[i])
        return bind

    try:
        bag = BagWriter(out, custom_data=custom_data)
    except HydrobenchError as err:
        raise MeasurementError(str(err)) from err
    with bag:
        for name, s in run.signals.items():
            if name in joints:
                continue
            sig = SIGNALS[name]
            topic = sig.topic_for(run.actuator)
            writer = bag.write_fluid_pressure if sig.is_pressure else bag.write_float64
            streams.append((t_ns_of[name], scalar(topic, writer), s.values))
        for g in groups:
            arrays = [run.signals[n].values if n in g else None for n in JOINT_ARRAYS]

            def joint_bind(vals: list[list[float] | None], w: Any = bag.write_joint_state
                           ) -> Callable[[int, int], None]:
                pv, vv, ev = vals

                def write(t: int, i: int) -> None:
                    w(joint_topic, t, joint_name,
                      pv[i] if pv is not None else empty,
                      vv[i] if vv is not None else empty,
                      ev[i] if ev is not None else empty)
                return write

            streams.append((t_ns_of[g[0]], joint_bind, arrays))
        if not streams:
            raise MeasurementError(f'{run.path}: no signals to write')
        start = min(int(t[0]) for t, _, _ in streams if len(t))
        end = max(int(t[-1]) for t, _, _ in streams if len(t))
        step = max(1, int(window * NS))
        cursors = [0] * len(streams)
        edge = start
        while edge <= end:
            edge += step
            parts_t, parts_s, parts_i, bound = [], [], [], []
            for k, (t, bind, vals) in enumerate(streams):
                i0 = cursors[k]
                i1 = int(np.searchsorted(t, edge, side='left')) if edge <= end else len(t)
                cursors[k] = i1
                if i1 <= i0:
                    bound.append(None)
                    continue
                parts_t.append(t[i0:i1])
                parts_s.append(np.full(i1 - i0, k, dtype=np.int64))
                parts_i.append(np.arange(i1 - i0, dtype=np.int64))
                if isinstance(vals, list):
                    bound.append(bind([None if v is None else v[i0:i1].tolist() for v in vals]))
                else:
                    bound.append(bind(vals[i0:i1].tolist()))
            if not parts_t:
                continue
            tt = np.concatenate(parts_t)
            ss = np.concatenate(parts_s)
            ii = np.concatenate(parts_i)
            order = np.lexsort((ss, tt))
            for t, s, i in zip(tt[order].tolist(), ss[order].tolist(), ii[order].tolist(),
                               strict=True):
                bound[s](t, i)
            count += len(order)
    return count
