"""Declarative configuration schema and validation of raw YAML data against it.

A schema is a tree of :class:`Section` objects whose leaves are :class:`Field` (one value)
and :class:`ListField` (a list of values, e.g. a K table). Everything written in a field
definition (``default``, ``min``, ``max``) uses the same language as the YAML file: a plain
number in the field's ``unit`` or a ``"number unit"`` string. :func:`validate` returns plain
nested dicts of SI floats, strings, ints, bools and lists, and reports every problem found
at once as a :class:`~hydrobench.config.errors.ConfigError`.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from typing import Any

from hydrobench.config.errors import ConfigError, Issue
from hydrobench.config.units import (
    KINDS,
    UnitError,
    describe_kind,
    describe_value,
    format_quantity,
    si_unit,
    to_si,
)

__all__ = [
    "MISSING",
    "PLAIN_KINDS",
    "Check",
    "Field",
    "ListField",
    "Section",
    "greater_than",
    "less_than",
    "validate",
]


class _Missing:
    """Type of MISSING, the 'no default given' marker (None is a legitimate default)."""

    def __repr__(self) -> str:
        return "MISSING"


#: Marker for "no default": an absent non-required field without default validates to None.
MISSING: Any = _Missing()

#: Field kinds that are not physical quantities.
PLAIN_KINDS = ("bool", "integer", "string", "choice")


class _BadValueError(Exception):
    """A value does not fit its field; the message is the problem text."""


def _join(path: str, name: str) -> str:
    """Dotted key of ``name`` inside the section at ``path``."""
    return f"{path}.{name}" if path else name


def _parent(key: str) -> str:
    """Dotted key one level up: 'a.b[2]' -> 'a.b' -> 'a' -> ''."""
    match = re.search(r"(\.[^.\[]*|\[\d+\])\Z", key)
    return key[: match.start()] if match else ""


@dataclass(frozen=True, kw_only=True)
class _Bounded:
    """The options a :class:`Field` and a :class:`ListField` share, by keyword: required,
    the datasheet unit, the bounds, the description and the source of the default."""

    required: bool = False
    unit: str | None = None
    min: Any = None
    max: Any = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    doc: str = ""
    source: str = ""


@dataclass(frozen=True)
class Field(_Bounded):
    """One configuration value of a given kind (a quantity kind from units, or a PLAIN_KIND).

    ``unit`` is the datasheet unit of plain numbers (SI if None) and of display in messages.
    ``min``/``max`` bound the value (inclusive unless ``min_exclusive``/``max_exclusive``).
    ``choices`` lists the allowed strings of a ``"choice"`` field. ``source`` records where
    the default comes from (datasheet, slides, paper ...). A field that is neither required
    nor given a default validates to None when absent; an explicit YAML null counts as absent.
    """

    kind: str
    default: Any = MISSING
    _: KW_ONLY
    choices: Sequence[str] | None = None
    _min: Any = field(init=False, repr=False, compare=False, default=None)
    _max: Any = field(init=False, repr=False, compare=False, default=None)
    _default: Any = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        kind = self.kind
        if kind not in KINDS and kind not in PLAIN_KINDS:
            raise ValueError(f"unknown field kind {kind!r}")
        if kind == "choice":
            if not self.choices or not all(isinstance(c, str) for c in self.choices):
                raise ValueError("a 'choice' field needs a non-empty list of string choices")
            object.__setattr__(self, "choices", tuple(self.choices))
        elif self.choices is not None:
            raise ValueError(f"choices given for a {kind!r} field; use kind 'choice'")
        if self.unit is not None:
            if kind not in KINDS:
                raise ValueError(f"unit given for a {kind!r} field")
            to_si(1.0, kind, self.unit)
        if self.required and self.default is not MISSING:
            raise ValueError("a required field cannot have a default")
        if (self.min is not None or self.max is not None) and kind not in (*KINDS, "integer"):
            raise ValueError(f"min/max given for a {kind!r} field")
        try:
            object.__setattr__(self, "_min", None if self.min is None else self._parse(self.min))
            object.__setattr__(self, "_max", None if self.max is None else self._parse(self.max))
            if self.default is not MISSING and self.default is not None:
                object.__setattr__(self, "_default", self._convert(self.default))
        except _BadValueError as exc:
            raise ValueError(f"invalid {kind} field definition: {exc}") from None

    @property
    def display_unit(self) -> str:
        """Unit used for plain numbers and in messages ('' for plain kinds)."""
        if self.kind in PLAIN_KINDS:
            return ""
        return self.unit if self.unit is not None else si_unit(self.kind)

    def expects(self) -> str:
        """What a valid value looks like, for 'missing value' messages."""
        if self.kind == "bool":
            return "true or false"
        if self.kind == "integer":
            return "an integer"
        if self.kind == "string":
            return "a text string"
        if self.kind == "choice":
            return "one of " + ", ".join(f"'{c}'" for c in self.choices or ())
        text = describe_kind(self.kind)
        if self.unit is not None and self.unit != si_unit(self.kind):
            text += f"; plain numbers are in {self.unit}"
        return text

    def show(self, value: Any) -> str:
        """A validated value as text for messages, quantities in the field's display unit."""
        if self.kind in KINDS:
            return format_quantity(value, self.display_unit)
        if self.kind == "bool":
            return "true" if value else "false"
        if self.kind in ("string", "choice"):
            return repr(value)
        return str(value)

    def _parse(self, value: Any) -> Any:
        """Read a raw value without bound checks; raise _BadValueError with the problem text."""
        kind = self.kind
        if kind == "bool":
            if isinstance(value, bool):
                return value
            raise _BadValueError(f"expected true or false, got {describe_value(value)}")
        if kind == "integer":
            if isinstance(value, int) and not isinstance(value, bool):
                return value
            raise _BadValueError(f"expected an integer, got {describe_value(value)}")
        if kind == "string":
            if isinstance(value, str):
                return value
            hint = " (quote it)" if isinstance(value, (bool, int, float)) else ""
            raise _BadValueError(f"expected a text string, got {describe_value(value)}{hint}")
        if kind == "choice":
            return self._parse_choice(value)
        try:
            return to_si(value, kind, self.unit)
        except UnitError as exc:
            raise _BadValueError(str(exc)) from None

    def _parse_choice(self, value: Any) -> str:
        """Check that a value is one of the allowed strings."""
        choices = tuple(self.choices or ())
        allowed = ", ".join(f"'{c}'" for c in choices)
        if not isinstance(value, str):
            raise _BadValueError(f"expected one of {allowed}, got {describe_value(value)}")
        if value in choices:
            return value
        close = difflib.get_close_matches(value, choices, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise _BadValueError(f"invalid choice '{value}' (allowed: {allowed}){hint}")

    def _convert(self, value: Any) -> Any:
        """Read and bound-check a raw value; raise _BadValueError with the problem text."""
        result = self._parse(value)
        low, high = self._min, self._max
        if low is not None and (result < low or (self.min_exclusive and result == low)):
            relation = "greater than" if self.min_exclusive else "at least"
            raise _BadValueError(f"must be {relation} {self.show(low)}, got {self.show(result)}")
        if high is not None and (result > high or (self.max_exclusive and result == high)):
            relation = "less than" if self.max_exclusive else "at most"
            raise _BadValueError(f"must be {relation} {self.show(high)}, got {self.show(result)}")
        return result

    def _default_value(self) -> Any:
        """Validated default (None if there is none)."""
        return self._default


@dataclass(frozen=True)
class ListField(_Bounded):
    """A list of values of one kind (e.g. a K table), each bounded like a :class:`Field`."""

    kind: str
    min_len: int = 0
    max_len: int | None = None
    _: KW_ONLY
    default: Any = MISSING
    _item: Field = field(init=False, repr=False, compare=False)
    _default: list[Any] | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self.kind == "choice":
            raise ValueError("a ListField cannot hold choices")
        if self.min_len < 0 or (self.max_len is not None and self.max_len < self.min_len):
            raise ValueError(f"invalid list length bounds {self.min_len}..{self.max_len}")
        if self.required and self.default is not MISSING:
            raise ValueError("a required field cannot have a default")
        item = Field(
            self.kind, unit=self.unit, min=self.min, max=self.max,
            min_exclusive=self.min_exclusive, max_exclusive=self.max_exclusive,
        )
        object.__setattr__(self, "_item", item)
        if self.default is not MISSING and self.default is not None:
            problems: list[tuple[str, str]] = []
            default = self._convert(self.default, "default", problems)
            if problems:
                raise ValueError(f"invalid ListField default: {problems[0][0]}: {problems[0][1]}")
            object.__setattr__(self, "_default", default)

    def expects(self) -> str:
        """What a valid value looks like, for 'missing value' messages."""
        return f"a list of values, each {self._item.expects()}"

    def show(self, value: Any) -> str:
        """A validated list as text for messages."""
        return "[" + ", ".join(self._item.show(v) for v in value) + "]"

    def _convert(self, value: Any, key: str, problems: list[tuple[str, str]]) -> list[Any] | None:
        """Validate a raw list, appending (key, problem) pairs; None if anything failed."""
        if not isinstance(value, (list, tuple)):
            problems.append((key, f"expected {self.expects()}, got {describe_value(value)}"))
            return None
        if len(value) < self.min_len:
            problems.append((key, f"expected at least {self.min_len} values, got {len(value)}"))
            return None
        if self.max_len is not None and len(value) > self.max_len:
            problems.append((key, f"expected at most {self.max_len} values, got {len(value)}"))
            return None
        result: list[Any] = []
        failed = False
        for index, item in enumerate(value):
            try:
                result.append(self._item._convert(item))
            except _BadValueError as exc:
                problems.append((f"{key}[{index}]", str(exc)))
                failed = True
        return None if failed else result

    def _default_value(self) -> list[Any] | None:
        """Validated default as a fresh list (None if there is none)."""
        return None if self._default is None else list(self._default)


@dataclass(frozen=True)
class Check:
    """A cross-field rule of a Section: ``predicate(section_values)`` must be true.

    ``key`` (dotted, relative to the section) is the value blamed in the error, ``problem``
    the text, and ``involves`` the other keys the rule reads: their values are shown in the
    message, and the check is skipped when any of them is None (an absent optional value).
    Checks of a section run only when everything inside that section validated.
    """

    predicate: Callable[[dict[str, Any]], bool]
    key: str
    problem: str
    involves: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        involves = (self.involves,) if isinstance(self.involves, str) else tuple(self.involves)
        object.__setattr__(self, "involves", involves)


def _lookup(values: Any, dotted: str) -> Any:
    """Value at a dotted key of validated section data, None where anything is absent."""
    for part in dotted.split("."):
        if not isinstance(values, Mapping):
            return None
        values = values.get(part)
    return values


def less_than(key: str, other: str, *, or_equal: bool = False) -> Check:
    """Check that value ``key`` is below value ``other`` (e.g. rod below bore diameter)."""
    if or_equal:
        return Check(lambda c: _lookup(c, key) <= _lookup(c, other), key,
                     f"must not be larger than {other}", (other,))
    return Check(lambda c: _lookup(c, key) < _lookup(c, other), key,
                 f"must be smaller than {other}", (other,))


def greater_than(key: str, other: str, *, or_equal: bool = False) -> Check:
    """Check that value ``key`` is above value ``other`` (e.g. relief above working pressure)."""
    if or_equal:
        return Check(lambda c: _lookup(c, key) >= _lookup(c, other), key,
                     f"must not be smaller than {other}", (other,))
    return Check(lambda c: _lookup(c, key) > _lookup(c, other), key,
                 f"must be larger than {other}", (other,))


@dataclass(frozen=True)
class Section:
    """A mapping of named fields and sub-sections, with optional cross-field checks.

    A non-optional section that is absent (or null) validates as if empty, so its defaults
    are filled in; an ``optional`` section that is absent or null validates to None.
    ``checks`` holds :class:`Check` objects or ``(predicate, key, problem[, involves])`` tuples.
    """

    fields: Mapping[str, Field | ListField | Section]
    doc: str = ""
    _: KW_ONLY
    optional: bool = False
    checks: Sequence[Check | tuple[Any, ...]] = ()

    def __post_init__(self) -> None:
        for name, entry in self.fields.items():
            if not isinstance(name, str) or not name or re.search(r"[.\[\]]", name):
                raise ValueError(f"invalid field name {name!r}")
            if not isinstance(entry, (Field, ListField, Section)):
                raise TypeError(f"field {name!r} is a {type(entry).__name__}, not a schema entry")
        object.__setattr__(self, "fields", dict(self.fields))
        checks = tuple(c if isinstance(c, Check) else Check(*c) for c in self.checks)
        for check in checks:
            for key in (check.key, *check.involves):
                self.entry(key)
        object.__setattr__(self, "checks", checks)

    def entry(self, dotted: str) -> Field | ListField | Section:
        """The schema entry at a dotted key relative to this section (ValueError if none)."""
        entry: Field | ListField | Section = self
        for part in dotted.split("."):
            if not isinstance(entry, Section) or part not in entry.fields:
                raise ValueError(f"no field {dotted!r} in this section")
            entry = entry.fields[part]
        return entry


def _suggestion(key: str, known: Sequence[str]) -> str:
    """Hint for an unknown key: a close match, else the allowed keys if there are few."""
    by_lower = {k.lower(): k for k in known}
    close = [by_lower[key.lower()]] if key.lower() in by_lower else difflib.get_close_matches(
        key, known, n=1)
    if close:
        return f" (did you mean '{close[0]}'?)"
    if not known:
        return " (this section takes no keys)"
    if len(known) <= 12:
        return " (allowed: " + ", ".join(known) + ")"
    return ""


class _Validator:
    """Walks raw data along a schema, collecting issues instead of stopping at the first."""

    def __init__(self, file: str, partial: bool, origins: Mapping[str, str]) -> None:
        self.file = file
        self.partial = partial
        self.origins = origins
        self.issues: list[Issue] = []

    def report(self, key: str, problem: str) -> None:
        """Record an issue against the file that supplied ``key`` (or one of its parents)."""
        owner = key
        while owner and owner not in self.origins:
            owner = _parent(owner)
        file = self.origins[owner] if owner else self.file
        self.issues.append(Issue(file, key, problem))

    def section(self, schema: Section, data: Mapping[Any, Any], path: str) -> dict[str, Any]:
        """Validate one section's raw mapping into a dict of converted values."""
        before = len(self.issues)
        known = list(schema.fields)
        for key in data:
            if not isinstance(key, str):
                self.report(_join(path, str(key)),
                            f"key {key!r} is not text (YAML reads unquoted numbers and "
                            "yes/no/on/off as non-text); quote it")
            elif key not in schema.fields:
                self.report(_join(path, key), "unknown key" + _suggestion(key, known))
        out: dict[str, Any] = {}
        for name, entry in schema.fields.items():
            key = _join(path, name)
            value = data.get(name)
            if isinstance(entry, Section):
                if value is None:
                    if self.partial:
                        continue
                    if entry.optional:
                        out[name] = None
                        continue
                    value = {}
                if not isinstance(value, Mapping):
                    self.report(key, f"expected a section of 'key: value' lines, got "
                                     f"{describe_value(value)}")
                    continue
                out[name] = self.section(entry, value, key)
            elif value is None:
                if self.partial:
                    continue
                if entry.required:
                    what = f"{entry.doc} ({entry.expects()})" if entry.doc else entry.expects()
                    self.report(key, f"missing required value: {what}")
                    continue
                out[name] = entry._default_value()
            else:
                converted = self.value(entry, value, key)
                if converted is not MISSING:
                    out[name] = converted
        if not self.partial and len(self.issues) == before:
            for check in schema.checks:
                self.check(schema, check, out, path)
        return out

    def value(self, entry: Field | ListField, value: Any, key: str) -> Any:
        """Convert one present value; MISSING if it was invalid (issue recorded)."""
        if isinstance(entry, ListField):
            problems: list[tuple[str, str]] = []
            result = entry._convert(value, key, problems)
            for problem_key, problem in problems:
                self.report(problem_key, problem)
            return MISSING if result is None else result
        try:
            return entry._convert(value)
        except _BadValueError as exc:
            self.report(key, str(exc))
            return MISSING

    def check(self, schema: Section, check: Check, values: dict[str, Any], path: str) -> None:
        """Run one cross-field check on a fully validated section."""
        keys = (check.key, *check.involves)
        found = [_lookup(values, k) for k in keys]
        if any(v is None for v in found) or check.predicate(values):
            return
        shown = []
        for key, value in zip(keys, found, strict=True):
            entry = schema.entry(key)
            if isinstance(entry, (Field, ListField)):
                shown.append(f"{key} = {entry.show(value)}")
        detail = f" ({', '.join(shown)})" if shown else ""
        self.report(_join(path, check.key), check.problem + detail)


def validate(
    data: Mapping[str, Any],
    schema: Section,
    file: str,
    *,
    partial: bool = False,
    origins: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """Validate raw YAML data against a schema and return nested dicts of SI values.

    Defaults are filled in and every problem is collected into one ConfigError naming
    ``file``, the dotted key and the problem. With ``partial=True`` (for an override layer)
    nothing is required, no defaults are filled and cross-checks are skipped: only the keys
    present are checked and returned. ``origins`` maps dotted keys to the file that supplied
    them (for merged layers); issues under such a key are reported against that file.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(file, "", f"top level must be a mapping of keys, got "
                                    f"{describe_value(data)}")
    validator = _Validator(file, partial, origins or {})
    result = validator.section(schema, data, "")
    if validator.issues:
        raise ConfigError.from_issues(validator.issues)
    return result
