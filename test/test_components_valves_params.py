"""Component parameter files: every shipped set loads; datasheet units in, SI out; errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrobench.cli.valves import _component_specs
from hydrobench.config.components import (
    COMPONENTS_DIR,
    Param,
    datasheet_value,
    describe,
    load,
    quantity_to_si,
)
from hydrobench.config.errors import ConfigError


def test_every_shipped_file_loads_and_every_file_is_known() -> None:
    specs = _component_specs()
    assert {p.stem for p in COMPONENTS_DIR.glob("*.yaml")} == set(specs)
    for name, spec in specs.items():
        values = load(COMPONENTS_DIR / f"{name}.yaml", spec)
        assert describe(values, spec)


def test_every_value_has_a_comment_saying_where_it_came_from() -> None:
    for path in COMPONENTS_DIR.glob("*.yaml"):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            text = line.strip()
            if not text or text.startswith("#") or text.endswith(":"):
                continue
            if ":" in text and not text.startswith(("[", "-")):
                assert "#" in line, f"{path.name}:{number}: no source comment"


def test_datasheet_units_to_si_and_back() -> None:
    assert quantity_to_si("20 N/mm", "stiffness") == 20e3
    assert quantity_to_si(20, "stiffness", "N/mm") == 20e3
    assert quantity_to_si("4 mm^2", "area") == pytest.approx(4e-6)
    assert quantity_to_si("26 mPa*s", "viscosity") == pytest.approx(0.026)
    assert quantity_to_si("50 mH", "inductance") == pytest.approx(0.05)
    assert quantity_to_si("100 bar", "pressure") == 1e7
    assert datasheet_value(20e3, Param("stiffness", "N/mm")) == "20 N/mm"
    assert datasheet_value(1e7, Param("pressure", "bar")) == "100 bar"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "valve.yaml"
    path.write_text(text)
    return path


SPEC = {"valve": {"spring_rate": Param("stiffness", "N/mm", positive=True),
                  "setting": Param("pressure", "bar"),
                  "damping": Param("choice", choices=("orifice", "piston")),
                  "edge": Param("edge"),
                  "note": Param("length", "mm", optional=True)}}


def test_all_problems_reported_at_once_with_file_and_key(tmp_path: Path) -> None:
    path = _write(tmp_path, "valve:\n  spring_rate: 20 N/bar\n  damping: laminar\n"
                            "  edge: {shape: triangle}\n  extra: 1\nmore: {}\n")
    with pytest.raises(ConfigError) as info:
        load(path, SPEC)
    text = str(info.value)
    assert f"{path}: valve.spring_rate: unknown unit" in text
    assert "valve.setting: missing" in text
    assert "valve.damping: expected one of orifice, piston" in text
    assert "valve.edge: expected a mapping with shape" in text
    assert "valve.extra: unknown parameter" in text
    assert "more: unknown section" in text
    assert "valve.note" not in text  # optional


def test_wrong_kind_and_sign_and_edge_keys(tmp_path: Path) -> None:
    path = _write(tmp_path, "valve:\n  spring_rate: -2 N/mm\n  setting: 3 l/min\n"
                            "  damping: piston\n  edge: {shape: triangular, grooves: 4}\n")
    with pytest.raises(ConfigError) as info:
        load(path, SPEC)
    text = str(info.value)
    assert "valve.spring_rate: must be positive" in text
    assert "valve.setting: '3 l/min' is a flow, expected a pressure" in text
    assert "valve.edge: a triangular edge needs angle" in text
