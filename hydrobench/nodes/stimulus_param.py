"""A stimulus as a node parameter: the launcher hands the signal node its stimulus as JSON,
so that node need not load (and validate) the scenario, which imports the model.

No ROS here: the launcher (nodes/graph.py) imports it.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from hydrobench.control import stimuli


def to_json(stimulus: Any) -> str:
    """``stimulus`` as JSON ({"kind": its class, its fields in SI}); '' for one that does not
    travel as a parameter (a sampled measurement)."""
    if isinstance(stimulus, stimuli.Sampled) or not dataclasses.is_dataclass(stimulus):
        return ''
    fields = {f.name: getattr(stimulus, f.name) for f in dataclasses.fields(stimulus) if f.init}
    return json.dumps({'kind': type(stimulus).__name__, **fields})


def from_json(text: str) -> Any:
    """The stimulus ``to_json`` wrote; ValueError if ``text`` is not one."""
    try:
        fields = json.loads(text)
        kind = fields.pop('kind')
        if kind not in stimuli.__dict__ or not dataclasses.is_dataclass(stimuli.__dict__[kind]):
            raise ValueError(f'unknown kind {kind!r}')
        return stimuli.__dict__[kind](**fields)
    except (TypeError, KeyError, AttributeError) as exc:
        raise ValueError(str(exc)) from None
