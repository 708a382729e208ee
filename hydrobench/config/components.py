"""Component parameter files (``config/components/*.yaml``): datasheet units in, SI out.

A file holds sections of ``key: value`` pairs written as datasheets write them
(``8 mm``, ``20 N/mm``, ``100 bar``, ``0.8 mm``, ``69 deg``); each component declares
the keys of its section with their kind and datasheet unit beside its kernels
(:class:`~hydrobench.model.components.spec.Param`, e.g. ``relief_spool.SPEC``), each test
circuit the keys of its ``test_circuit`` section. :data:`SHIPPED` names the spec of every
shipped file, :func:`shipped` reads one in SI. Kinds known to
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
from importlib import import_module
from pathlib import Path
from typing import Any

import hydrobench.circuits
from hydrobench.config.errors import ConfigError, Issue
from hydrobench.config.loader import load_yaml
from hydrobench.config.units import KINDS, UnitError, describe_value, from_si, to_si
from hydrobench.model.components.spec import EDGE_COMMON, EDGE_KEYS, Param

__all__ = ["COMPONENTS_DIR", "EXTRA_KINDS", "SHIPPED", "Param",  # noqa: F822 (SHIPPED: PEP 562)
           "component_values", "convert", "datasheet_value", "describe", "load",
           "load_component", "quantity_to_si", "relief_kind", "shipped", "shipped_spec"]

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


def _edge(value: Any) -> dict[str, Any]:
    """An edge mapping {shape, its geometry, overlap, discharge_coefficient, leakage} in SI."""
    if not isinstance(value, dict) or value.get("shape") not in EDGE_KEYS:
        raise UnitError(f"expected a mapping with shape: one of {', '.join(EDGE_KEYS)}")
    keys = EDGE_KEYS[value["shape"]]
    unknown = set(value) - set(keys) - set(EDGE_COMMON) - {"shape"}
    if unknown:
        raise UnitError(f"unknown keys for a {value['shape']} edge: {', '.join(sorted(unknown))}"
                        f" (expected {', '.join(keys)})")
    edge: dict[str, Any] = {"shape": value["shape"]}
    for key, (kind, unit) in {**keys, **EDGE_COMMON}.items():
        if key not in value:
            if key in keys:
                raise UnitError(f"a {value['shape']} edge needs {key}")
            continue
        edge[key] = quantity_to_si(value[key], kind, unit or None)
    return edge


def _table_value(value: Any, kind: str) -> float:
    """One table entry in SI; a plain number is taken in the kind's SI unit."""
    return quantity_to_si(value, kind)


def convert(value: Any, param: Param) -> Any:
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
                values[key] = convert(raw[key], param)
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


_SHIPPED_AT: dict[str, tuple[str, str, str | None]] = {
    "relief_valve_spool": ("relief_valve", "SPECS", "SPOOL"),
    "relief_valve_poppet": ("relief_valve", "SPECS", "POPPET"),
    "pressure_reducing_valve": ("pressure_reducing", "SPEC", None),
    "flow_control_valve_2way": ("flow_control_2way", "SPEC", None),
    "flow_control_valve_3way": ("flow_control_3way", "SPEC", None),
    "counterbalance_valve": ("counterbalance", "SPEC", None),
    "accumulator": ("accumulator", "SPEC", None),
    "proportional_valve": ("directional_valve", "SPEC_SOLENOID", None),
    "semi_empirical_directional": ("directional_valve", "SPEC_CV", None),
    "semi_empirical_relief": ("semi_empirical_relief", "SPEC", None),
    "restriction_table": ("restriction", "SPEC", None),
}
"""File name -> (module of hydrobench.circuits, its spec's name, the key of a variant): where
each shipped file's spec lives, so that only the circuit a caller names is imported (the
package itself, imported above, is only a docstring)."""


_SHIPPED_IN_MODEL: dict[str, tuple[str, str, str]] = {
    "valve_compensator": ("flow_control_2way", "COMPENSATOR_SPEC", "valve"),
}
"""Shipped files of parts placed inside another component (no test circuit of their own):
file name -> (module of hydrobench.model.components, its spec's name, the file's section),
imported on first use (reading a scenario needs only the spec)."""


def shipped_spec(name: str) -> dict[str, Mapping[str, Param]]:
    """{section: spec} of the shipped file ``name`` (a key of :data:`SHIPPED`); imports
    only that file's test circuit, not the others and their kernels."""
    if name in _SHIPPED_IN_MODEL:
        module_name, attribute, section = _SHIPPED_IN_MODEL[name]
        module = import_module(f"hydrobench.model.components.{module_name}")
        return {section: getattr(module, attribute)}
    module_name, attribute, variant = _SHIPPED_AT[name]
    module = import_module(f"{hydrobench.circuits.__name__}.{module_name}")
    spec = getattr(module, attribute)
    return spec if variant is None else spec[getattr(module, variant)]


def __getattr__(name: str) -> Any:
    """``SHIPPED`` (every shipped spec) on first use (PEP 562), importing every circuit."""
    if name == "SHIPPED":
        value = {file: shipped_spec(file) for file in (*_SHIPPED_AT, *_SHIPPED_IN_MODEL)}
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def shipped(name: str) -> dict[str, dict[str, Any]]:
    """The shipped parameter set ``name`` (a key of :data:`SHIPPED`) in SI."""
    return load_component(name, shipped_spec(name))


PLACEABLE = {
    "relief_spool": ("relief_valve_spool", "valve"),
    "relief_poppet": ("relief_valve_poppet", "valve"),
    "accumulator": ("accumulator", "accumulator"),
    "counterbalance": ("counterbalance_valve", "valve"),
    "flow_control": ("flow_control_valve_2way", "valve"),
    "compensator": ("valve_compensator", "valve"),
}
"""The chapter-2 components a bench file can place: kind -> (shipped file, section)."""


def component_values(kind: str, given: str | Mapping[str, Any] | None) -> dict[str, Any]:
    """SI values of a placed component's section (``kind`` of :data:`PLACEABLE`).

    ``given`` is a component file name (``config/components/<name>.yaml``), a path to a
    component file, an inline mapping of the section's keys, or None for the shipped
    file. Raises ValueError with the file, the key and the problem.
    """
    name, section, params = component_spec(kind)
    raw, where = raw_section(name if given is None else given, section)
    problems = [f"{where}{key}: unknown parameter" for key in raw if key not in params]
    values: dict[str, Any] = {}
    for key, param in params.items():
        if raw.get(key) is None:
            if param.optional:
                values[key] = None
            else:
                problems.append(f"{where}{key}: missing")
            continue
        try:
            values[key] = convert(raw[key], param)
        except UnitError as exc:
            problems.append(f"{where}{key}: {exc}")
    if problems:
        raise ValueError("; ".join(problems))
    return values


def component_spec(kind: str) -> tuple[str, str, Mapping[str, Param]]:
    """(shipped file name, section, {key: Param}) of a placeable component ``kind``."""
    if kind not in PLACEABLE:
        raise ValueError(f"unknown component kind {kind!r}")
    name, section = PLACEABLE[kind]
    return name, section, shipped_spec(name)[section]


def relief_kind(given: str | Mapping[str, Any]) -> str:
    """'relief_poppet' for parameters with a seat_diameter, else 'relief_spool'."""
    raw, _ = raw_section(given, "valve")
    return "relief_poppet" if "seat_diameter" in raw else "relief_spool"


def raw_section(given: str | Mapping[str, Any], section: str) -> tuple[Mapping[str, Any], str]:
    """(raw mapping, message prefix) of a component file's ``section`` or an inline mapping."""
    if isinstance(given, str):
        path = Path(given)
        if path.suffix not in (".yaml", ".yml"):
            path = COMPONENTS_DIR / f"{given}.yaml"
        if not path.is_file():
            raise ValueError(f"no component file {path}")
        try:
            data = load_yaml(str(path))
        except ConfigError as exc:
            raise ValueError(str(exc)) from None
        raw = data.get(section) if isinstance(data, Mapping) else None
        where = f"{path}: {section}."
        if not isinstance(raw, Mapping):
            raise ValueError(f"{path} has no '{section}' section")
        return raw, where
    return given, ""
