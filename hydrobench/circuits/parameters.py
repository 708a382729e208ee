"""Component parameter files (``config/components/*.yaml``): datasheet units in, SI out.

A file holds sections of ``key: value`` pairs written as datasheets write them
(``8 mm``, ``20 N/mm``, ``100 bar``, ``0.8 mm``, ``69 deg``); each circuit declares the
keys it needs with their kind and datasheet unit (:class:`Param`). Kinds known to
:mod:`hydrobench.config.units` are converted by its ``to_si``; the few kinds a valve
needs beyond the bench's (spring rate, area, viscosity, coil data, Kv) are converted
here. Problems are reported as one :class:`~hydrobench.config.errors.ConfigError`
naming the file, the dotted key and the problem, all at once.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydrobench.config.errors import ConfigError, Issue
from hydrobench.config.loader import load_yaml
from hydrobench.config.units import KINDS, UnitError, describe_value, from_si, to_si

COMPONENTS_DIR = Path(os.environ.get("HYDROBENCH_COMPONENTS_DIR")
                      or Path(__file__).resolve().parents[2] / "config" / "components")
"""The shipped parameter sets (the checkout's ``config/components``, or the directory
named by ``HYDROBENCH_COMPONENTS_DIR``, e.g. an installed share directory)."""

EXTRA_KINDS: dict[str, dict[str, float]] = {
    "stiffness": {"N/m": 1.0, "N/mm": 1e3, "kN/m": 1e3, "kN/mm": 1e6},
    "area": {"m^2": 1.0, "cm^2": 1e-4, "mm^2": 1e-6},
    "viscosity": {"Pa*s": 1.0, "mPa*s": 1e-3, "cP": 1e-3},
    "force_constant": {"N/A": 1.0},
    "resistance": {"ohm": 1.0},
    "inductance": {"H": 1.0, "mH": 1e-3},
    "kv": {"m^3/h": 1.0},
}
"""Quantity kinds beyond hydrobench.config.units, unit -> SI factor (first unit is SI)."""

_QUANTITY = re.compile(r"\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*\Z")


@dataclass(frozen=True)
class Param:
    """One parameter: its kind, the datasheet unit of plain numbers, bounds, a description.

    ``kind`` is a units kind, an EXTRA_KINDS kind, ``"choice"`` (with ``choices``),
    ``"table"`` (a list of [a, b] pairs of the kinds in ``columns``), ``"list"`` (a list
    of quantities of the kind ``columns[0]`` in the datasheet unit ``unit``) or ``"edge"``
    (a control edge's geometry, see :data:`EDGE_KEYS`). An ``optional`` parameter may be
    left out and is then None.
    """

    kind: str
    unit: str | None = None
    doc: str = ""
    positive: bool = False
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] = ()
    columns: tuple[str, str] = ("", "")
    optional: bool = False


def _extra_to_si(value: Any, kind: str, unit: str | None) -> float:
    """Convert a value of an EXTRA_KINDS kind to SI; raise UnitError naming the problem."""
    units = EXTRA_KINDS[kind]
    default = unit or next(iter(units))
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise UnitError(f"expected a {kind.replace('_', ' ')} in {default}, "
                        f"got {describe_value(value)}")
    if isinstance(value, str):
        match = _QUANTITY.match(value)
        if match is None:
            raise UnitError(f"'{value}' is not a quantity (expected e.g. '1 {default}')")
        number, text = float(match.group(1)), match.group(2).replace(" ", "") or default
    else:
        number, text = float(value), default
    text = text.replace("·", "*").replace("²", "^2").replace("Ω", "ohm")
    if text not in units:
        raise UnitError(f"unknown unit '{text}' for a {kind.replace('_', ' ')} "
                        f"(use one of {', '.join(units)})")
    if not math.isfinite(number):
        raise UnitError(f"'{value}' is not a finite number")
    return number * units[text]


def quantity_to_si(value: Any, kind: str, unit: str | None = None) -> float:
    """One quantity in SI: a number in ``unit`` (datasheet unit) or a "number unit" string."""
    if kind in EXTRA_KINDS:
        return _extra_to_si(value, kind, unit)
    return to_si(value, kind, unit)


EDGE_KEYS: dict[str, dict[str, tuple[str, str]]] = {
    "sharp_spool": {"diameter": ("length", "mm")},
    "poppet_cone": {"diameter": ("length", "mm"), "angle": ("angle", "deg")},
    "seat_cone": {"diameter": ("length", "mm"), "angle": ("angle", "deg")},
    "triangular": {"grooves": ("number", ""), "angle": ("angle", "deg")},
    "rectangular": {"grooves": ("number", ""), "width": ("length", "mm")},
    "circular": {"holes": ("number", ""), "diameter": ("length", "mm")},
}
"""The geometric keys of each edge shape (chapter Eq. 2.30-2.35), in the order (g1, g2)."""
_EDGE_COMMON = {"overlap": ("length", "mm"), "discharge_coefficient": ("number", ""),
                "leakage": ("orifice", "l/(min*bar^0.5)")}


def _edge(value: Any) -> dict[str, Any]:
    """An edge mapping {shape, its geometry, overlap, discharge_coefficient, leakage} in SI."""
    if not isinstance(value, dict) or value.get("shape") not in EDGE_KEYS:
        raise UnitError(f"expected a mapping with shape: one of {', '.join(EDGE_KEYS)}")
    keys = EDGE_KEYS[value["shape"]]
    unknown = set(value) - set(keys) - set(_EDGE_COMMON) - {"shape"}
    if unknown:
        raise UnitError(f"unknown keys for a {value['shape']} edge: {', '.join(sorted(unknown))}"
                        f" (expected {', '.join(keys)})")
    edge: dict[str, Any] = {"shape": value["shape"]}
    for key, (kind, unit) in {**keys, **_EDGE_COMMON}.items():
        if key not in value:
            if key in keys:
                raise UnitError(f"a {value['shape']} edge needs {key}")
            continue
        edge[key] = quantity_to_si(value[key], kind, unit or None)
    return edge


def edge_row(edge: Mapping[str, Any]) -> list[float]:
    """The row (shape, g1, g2, lap, Cd, K_leak) of ``directional``'s edge table."""
    from hydrobench.model.components import directional

    g = [edge[key] for key in EDGE_KEYS[edge["shape"]]]
    return directional.edge_row(edge["shape"], g[0], g[1] if len(g) > 1 else 0.0,
                                edge.get("overlap", 0.0), edge.get("discharge_coefficient", 0.61),
                                edge.get("leakage", 0.0))


def _table_value(value: Any, kind: str) -> float:
    """One table entry in SI; a plain number is taken in the kind's SI unit."""
    return quantity_to_si(value, kind)


def _convert(value: Any, param: Param) -> Any:
    """The SI value of one raw YAML value; raise UnitError with the problem text."""
    if param.kind == "choice":
        if value not in param.choices:
            raise UnitError(f"expected one of {', '.join(param.choices)}, "
                            f"got {describe_value(value)}")
        return value
    if param.kind == "table":
        if not isinstance(value, list) or not value:
            raise UnitError(f"expected a list of [{param.columns[0]}, {param.columns[1]}] "
                            f"pairs, got {describe_value(value)}")
        rows = []
        for row in value:
            if not isinstance(row, list) or len(row) != 2:
                raise UnitError("every table row must be a pair [a, b]")
            rows.append((_table_value(row[0], param.columns[0]),
                         _table_value(row[1], param.columns[1])))
        return rows
    if param.kind == "edge":
        return _edge(value)
    if param.kind == "list":
        if not isinstance(value, list) or not value:
            raise UnitError(f"expected a list of values, got {describe_value(value)}")
        return [quantity_to_si(item, param.columns[0], param.unit) for item in value]
    number = quantity_to_si(value, param.kind, param.unit)
    if param.positive and number <= 0.0:
        raise UnitError(f"must be positive, got {value}")
    if param.min is not None and number < param.min:
        raise UnitError(f"must be at least {param.min:g} (SI), got {value}")
    if param.max is not None and number > param.max:
        raise UnitError(f"must be at most {param.max:g} (SI), got {value}")
    return number


def load(path: str | Path, spec: Mapping[str, Mapping[str, Param]]) -> dict[str, dict[str, Any]]:
    """Read a component file against ``spec`` ({section: {key: Param}}); SI values out.

    Every key of the spec must be present and no other; all problems are reported
    together as one ConfigError.
    """
    file = str(path)
    data = load_yaml(file)
    issues: list[Issue] = []
    result: dict[str, dict[str, Any]] = {}
    for name in data:
        if name not in spec:
            issues.append(Issue(file, str(name), f"unknown section (known: {', '.join(spec)})"))
    for section, params in spec.items():
        raw = data.get(section)
        if not isinstance(raw, dict):
            issues.append(Issue(file, section, "missing section (a mapping of parameters)"))
            continue
        values: dict[str, Any] = {}
        for key in raw:
            if key not in params:
                issues.append(Issue(file, f"{section}.{key}", "unknown parameter"))
        for key, param in params.items():
            if key not in raw or raw[key] is None:
                if param.optional:
                    values[key] = None
                else:
                    issues.append(Issue(file, f"{section}.{key}", "missing"))
                continue
            try:
                values[key] = _convert(raw[key], param)
            except UnitError as exc:
                issues.append(Issue(file, f"{section}.{key}", str(exc)))
        result[section] = values
    if issues:
        raise ConfigError.from_issues(issues)
    return result


def load_component(name: str, spec: Mapping[str, Mapping[str, Param]]) -> dict[str, dict[str, Any]]:
    """The shipped parameter set ``config/components/<name>.yaml`` in SI."""
    return load(COMPONENTS_DIR / f"{name}.yaml", spec)


def datasheet_value(value_si: float, param: Param) -> str:
    """An SI value written back in the parameter's datasheet unit, e.g. '20 N/mm'."""
    if param.kind in ("choice", "table", "list", "edge") or param.unit is None:
        return str(value_si)
    if param.kind in EXTRA_KINDS:
        number = value_si / EXTRA_KINDS[param.kind][param.unit]
    elif param.kind in KINDS:
        number = from_si(value_si, param.unit)
    else:
        return str(value_si)
    return f"{number:.6g} {param.unit}".strip()


def describe(values: Mapping[str, Mapping[str, Any]],
             spec: Mapping[str, Mapping[str, Param]]) -> list[tuple[str, str, str]]:
    """Rows (dotted key, datasheet value, SI value) of a loaded parameter set."""
    rows = []
    for section, params in spec.items():
        for key, param in params.items():
            value = values[section][key]
            if value is None:
                continue
            if param.kind == "list" and param.unit is not None:
                item = Param(param.columns[0], param.unit)
                shown = ", ".join(datasheet_value(v, item) for v in value)
                rows.append((f"{section}.{key}", f"[{shown}]", str([float(v) for v in value])))
            elif param.kind in ("choice", "table", "list", "edge"):
                rows.append((f"{section}.{key}", str(value), str(value)))
            else:
                rows.append((f"{section}.{key}", datasheet_value(value, param), f"{value:.6g}"))
    return rows


DAMPING_SPEC: dict[str, Param] = {
    "damping": Param("choice", choices=("orifice", "piston"),
                     doc="damping orifice (Eq. 2.42-2.46) or damping piston (Eq. 2.47-2.50)"),
    "damping_diameter": Param("length", "mm", "diameter of the damped chamber or piston "
                              "(spool valves: the spool's own end if left out)",
                              positive=True, optional=True),
    "damping_orifice_diameter": Param("length", "mm", "damping orifice (orifice damping)",
                                      positive=True, optional=True),
    "damping_gap": Param("length", "um", "radial clearance h of the damping piston",
                         positive=True, optional=True),
    "damping_length": Param("length", "mm", "gap length l of the damping piston",
                            positive=True, optional=True),
    "damping_eccentricity": Param("length", "um", "eccentricity e of the damping piston",
                                  min=0.0, optional=True),
    "viscosity": Param("viscosity", "mPa*s", "dynamic viscosity of the oil (piston damping)",
                       positive=True, optional=True),
    "damping_smoothing": Param("pressure", "Pa", "dp0 of Eq. 2.14 for the damping orifice",
                               positive=True),
}
"""The damping keys every pressure-valve section shares."""


def damping_args(values: Mapping[str, Any], default_diameter: float | None, density: float,
                 discharge_coefficient: float, where: str = "valve") -> dict[str, float]:
    """Keyword arguments (damping_kind, area, damping_k, damping_c) for a valve's pack().

    Raises ValueError naming the keys the chosen damping lacks.
    """
    from hydrobench.model.components import damping

    diameter = values.get("damping_diameter") or default_diameter
    if diameter is None:
        raise ValueError(f"{where}.damping_diameter is needed")
    area = math.pi * diameter * diameter / 4.0
    kind = damping.KINDS[values["damping"]]
    if kind == damping.ORIFICE:
        if values.get("damping_orifice_diameter") is None:
            raise ValueError(f"{where}.damping_orifice_diameter is needed for orifice damping")
        k0 = damping.orifice_coefficient(discharge_coefficient,
                                         values["damping_orifice_diameter"], density)
        return {"damping_kind": kind, "area": area, "damping_k": k0, "damping_c": 0.0}
    needed = ("damping_gap", "damping_length", "viscosity")
    missing = [f"{where}.{k}" for k in needed if values.get(k) is None]
    if missing:
        raise ValueError(f"piston damping needs {', '.join(missing)}")
    c = damping.piston_coefficient(area, diameter, values["damping_gap"],
                                   values["damping_length"],
                                   values.get("damping_eccentricity") or 0.0,
                                   values["viscosity"])
    return {"damping_kind": kind, "area": area, "damping_k": 0.0, "damping_c": c}


def spool_valve_vector(valve: Mapping[str, Any], diameter: float) -> np.ndarray:
    """Parameter vector (model.components.spool_valve layout) of a spool-type pressure or
    flow valve from its SI ``valve`` section; ``diameter`` is its spool's, m."""
    from hydrobench.model.components import spool_valve

    rho, cd, kj = valve["density"], valve["discharge_coefficient"], valve["spring_rate"]
    damp = damping_args(valve, diameter, rho, cd)
    return spool_valve.pack(
        diameter=diameter, discharge_coefficient=cd, jet_angle=valve["jet_angle"], spring=kj,
        preload=spool_valve.preload_from_setting(valve["setting"], diameter, kj),
        damping_kind=damp["damping_kind"], damping_k=damp["damping_k"],
        damping_c=damp["damping_c"], max_opening=valve["max_opening"], density=rho,
        dp0=valve["smoothing"], dp0_damping=valve["damping_smoothing"])
