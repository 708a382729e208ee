"""Configuration layer: YAML in datasheet units, validated against a schema, SI on output.

Errors are ConfigError instances whose ``str()`` is one ``"{file}: {key}: {problem}"`` line
per issue, meant to be printed to the user as-is (no traceback).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_EXPORTS = {
    "Check": "hydrobench.config.schema",
    "ConfigError": "hydrobench.config.errors",
    "Field": "hydrobench.config.schema",
    "Issue": "hydrobench.config.errors",
    "KINDS": "hydrobench.config.units",
    "ListField": "hydrobench.config.schema",
    "MISSING": "hydrobench.config.schema",
    "PLAIN_KINDS": "hydrobench.config.schema",
    "Section": "hydrobench.config.schema",
    "UnitError": "hydrobench.config.units",
    "deep_merge": "hydrobench.config.loader",
    "describe_kind": "hydrobench.config.units",
    "format_quantity": "hydrobench.config.units",
    "from_si": "hydrobench.config.units",
    "greater_than": "hydrobench.config.schema",
    "kind_of": "hydrobench.config.units",
    "less_than": "hydrobench.config.schema",
    "load": "hydrobench.config.loader",
    "load_yaml": "hydrobench.config.loader",
    "si_unit": "hydrobench.config.units",
    "to_si": "hydrobench.config.units",
    "units_of": "hydrobench.config.units",
    "validate": "hydrobench.config.schema",
}

__all__ = [
    "KINDS",
    "MISSING",
    "PLAIN_KINDS",
    "Check",
    "ConfigError",
    "Field",
    "Issue",
    "ListField",
    "Section",
    "UnitError",
    "deep_merge",
    "describe_kind",
    "format_quantity",
    "from_si",
    "greater_than",
    "kind_of",
    "less_than",
    "load",
    "load_yaml",
    "si_unit",
    "to_si",
    "units_of",
    "validate",
]


def __getattr__(name: str) -> Any:
    """Import an exported name on first use, so that ``hydrobench.config.units`` alone does
    not load the YAML parser (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hydrobench.config' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value
