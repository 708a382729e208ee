"""Configuration layer: YAML in datasheet units, validated against a schema, SI on output.

Errors are ConfigError instances whose ``str()`` is one ``"{file}: {key}: {problem}"`` line
per issue, meant to be printed to the user as-is (no traceback).
"""

from hydrobench.config.errors import ConfigError, Issue
from hydrobench.config.loader import deep_merge, load, load_yaml
from hydrobench.config.schema import (
    MISSING,
    PLAIN_KINDS,
    Check,
    Field,
    ListField,
    Section,
    greater_than,
    less_than,
    validate,
)
from hydrobench.config.units import (
    KINDS,
    UnitError,
    describe_kind,
    format_quantity,
    from_si,
    kind_of,
    si_unit,
    to_si,
    units_of,
)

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
