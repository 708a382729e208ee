"""Dotted parameter keys: inline overrides of placed components, get/set in SI, bounds in
datasheet units, and the fitted bench file written with its comments."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrobench.analysis import AnalysisError
from hydrobench.analysis import fit as FT
from hydrobench.config import parameters as P
from hydrobench.config.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
HEAD = "bench: ../bench.yaml\ncircuit: open_loop\nduration: 1 s\nbench_overrides:\n"


def scenario(tmp_path: Path, overrides: str):  # noqa: ANN201
    from hydrobench.config.scenario import load_scenario

    folder = tmp_path / "scenarios"
    folder.mkdir(exist_ok=True)
    (tmp_path / "bench.yaml").write_text((REPO / "config" / "bench.yaml").read_text())
    path = folder / "s.yaml"
    path.write_text(HEAD + overrides, encoding="utf-8")
    return load_scenario(path)


def test_component_parameters_are_overridden_inline(tmp_path: Path) -> None:
    sc = scenario(tmp_path, "  lines.a.counterbalance.parameters: counterbalance_valve\n"
                            "  lines.a.counterbalance.setting: 150 bar\n"
                            "  lines.a.counterbalance: {pilot_ratio: 6, spring_rate: 250}\n"
                            "  cylinder.load_force: 10 kN\n")
    assert P.get_value(sc.bench, "lines.a.counterbalance.setting") == pytest.approx(150e5)
    assert P.get_value(sc.bench, "lines.a.counterbalance.pilot_ratio") == 6.0
    assert P.get_value(sc.bench, "lines.a.counterbalance.spring_rate") == pytest.approx(250e3)
    # the rest comes from config/components/counterbalance_valve.yaml: 8 mm seat
    assert P.get_value(sc.bench, "lines.a.counterbalance.seat_diameter") == pytest.approx(8e-3)
    assert sc.bench["cylinder"]["load_force"] == 10e3


def test_the_packed_model_uses_the_overridden_setting(tmp_path: Path) -> None:
    """The setting reaches the component's kernel vector: the same as the shipped file's
    values with the setting replaced, and not the shipped vector."""
    from hydrobench.config.bench import component_values
    from hydrobench.model.components import counterbalance

    sc = scenario(tmp_path, "  lines.a.counterbalance.parameters: counterbalance_valve\n"
                            "  lines.a.counterbalance.setting: 150 bar\n")
    given = sc.bench["lines"]["a"]["counterbalance"]["parameters"]
    shipped = component_values("counterbalance", "counterbalance_valve")
    ours = counterbalance.vector(component_values("counterbalance", given))
    ref = counterbalance.vector({**shipped, "setting": 150e5})
    assert list(ours) == pytest.approx(list(ref))
    assert list(ours) != pytest.approx(list(counterbalance.vector(shipped)))


@pytest.mark.parametrize(("text", "key", "problem"), [
    ("  lines.a.counterbalance: {parameters: counterbalance_valve, setting: -3 bar}\n",
     "bench_overrides.lines.a.counterbalance.setting", "must be positive"),
    ("  lines.a.counterbalance: {parameters: counterbalance_valve, setting: 3 mm}\n",
     "bench_overrides.lines.a.counterbalance.setting", "expected a pressure"),
    ("  lines.a.counterbalance: {parameters: counterbalance_valve, setings: 100 bar}\n",
     "bench_overrides.lines.a.counterbalance.setings", "did you mean 'setting'"),
    ("  lines.b.counterbalance.setting: 100 bar\n",
     "bench_overrides.lines.b.counterbalance.setting", "there is no lines.b.counterbalance"),
    ("  supply.relief_valve.setting: 100 bar\n",
     "bench_overrides.supply.relief_valve.setting", "model is 'static'"),
    ("  cylinder.mass: 10 kg\n  cylinder: {mass: 20 kg}\n",
     "bench_overrides.cylinder.mass", "given twice"),
])
def test_bad_component_overrides_name_file_key_and_problem(tmp_path: Path, text: str,
                                                           key: str, problem: str) -> None:
    with pytest.raises(ConfigError) as err:
        scenario(tmp_path, text)
    assert err.value.file.endswith("s.yaml")
    assert err.value.key == key
    assert problem in err.value.problem


def test_relief_and_flow_control_parameters(tmp_path: Path) -> None:
    sc = scenario(tmp_path, "  supply: {type: pump, relief_valve: {model: spool}}\n"
                            "  supply.relief_valve.setting: 120 bar\n"
                            "  lines.b.flow_control.parameters: flow_control_valve_2way\n"
                            "  lines.b.flow_control.throttle_area: 3 mm^2\n")
    assert P.get_value(sc.bench, "supply.relief_valve.setting") == pytest.approx(120e5)
    assert P.get_value(sc.bench, "lines.b.flow_control.throttle_area") == pytest.approx(3e-6)


def test_dotted_keys_get_and_set_in_si(tmp_path: Path) -> None:
    from hydrobench.model.orifice import k_from_nominal

    sc = scenario(tmp_path, "  lines.a.counterbalance.parameters: counterbalance_valve\n")
    # derived defaults: the datasheet's K0 (0.45 l/min at 50 bar per edge), mid-stroke
    k0 = k_from_nominal(0.45 / 60000, 50e5)
    assert P.get_value(sc.bench, "valve.edges.at.k_zero") == pytest.approx(k0)
    assert P.get_value(sc.bench, "valve.edges.pb.overlap") == 0.0
    assert P.get_value(sc.bench, "cylinder.initial_position") == pytest.approx(0.15)
    bench = P.with_values(sc.bench, {"lines.a.counterbalance.setting": 1.2e7,
                                     "lines.a.counterbalance.pilot_ratio": 3.0,
                                     "valve.edges.pa.k_zero": 2e-9})
    assert P.get_value(bench, "lines.a.counterbalance.setting") == pytest.approx(1.2e7)
    assert P.get_value(bench, "lines.a.counterbalance.pilot_ratio") == 3.0
    assert bench["valve"]["edges"]["pa"]["k_zero"] == 2e-9
    assert bench["valve"]["edges"]["at"] is None
    assert P.get_value(sc.bench, "lines.a.counterbalance.setting") == pytest.approx(130e5)
    with pytest.raises(P.ParameterError, match="outside its range"):
        P.with_values(sc.bench, {"valve.tau": -1.0})
    with pytest.raises(P.ParameterError, match="ambiguous"):
        P.resolve("setting")
    assert P.resolve("a.counterbalance.pilot_ratio") == "lines.a.counterbalance.pilot_ratio"


def test_bounds_in_datasheet_units() -> None:
    keys = ["lines.a.counterbalance.setting", "valve.nominal_flow", "valve.tau"]
    bounds = FT.parse_bounds("lines.a.counterbalance.setting=80bar:200 bar,"
                             "valve.nominal_flow=20 l/min:80 l/min,valve.tau=0.001:0.02", keys)
    assert bounds[keys[0]] == pytest.approx((80e5, 200e5))
    assert bounds[keys[1]] == pytest.approx((20 / 60000, 80 / 60000))
    assert bounds[keys[2]] == (0.001, 0.02)                       # plain numbers: SI
    with pytest.raises(AnalysisError, match="expected a pressure"):
        FT.parse_bounds("lines.a.counterbalance.setting=80 mm:200 bar", keys)
    assert FT.parse_window("2:12") == (2.0, 12.0)
    assert FT.parse_window("500 ms:3 s") == (0.5, 3.0)
    with pytest.raises(AnalysisError):
        FT.parse_window("3:2")


def test_fitted_bench_file_keeps_comments_and_loads(tmp_path: Path) -> None:
    from hydrobench.config.bench import BENCH
    from hydrobench.config.loader import load
    from hydrobench.config.scenario import load_scenario
    from hydrobench.config.writer import write_scenario_bench

    path = REPO / "config" / "scenarios" / "counterbalance_load.yaml"
    out = write_scenario_bench(path, tmp_path / "fitted.yaml",
                               {"lines.a.counterbalance.setting": 142.5e5,
                                "valve.nominal_flow": 42 / 60000,
                                "valve.edges.pa.k_zero": 2e-9},
                               header="fitted to lowering.mcap",
                               comments={"lines.a.counterbalance.setting": "fitted +- 1 bar"})
    text = out.read_text()
    assert text.startswith("# fitted to lowering.mcap")
    assert "# effective Be: Merritt's practical" in text          # the bench file's comments
    assert "setting: 142.5 bar  # fitted +- 1 bar" in text
    bench = load(out, BENCH)
    assert bench["valve"]["nominal_flow"] == pytest.approx(42 / 60000)
    assert bench["cylinder"]["load_force"] == 10e3                 # the scenario's override
    assert P.get_value(bench, "lines.a.counterbalance.setting") == pytest.approx(142.5e5)
    assert P.get_value(bench, "valve.edges.pa.k_zero") == pytest.approx(2e-9)
    original = load_scenario(path).bench
    assert P.get_value(bench, "lines.a.counterbalance.pilot_ratio") == P.get_value(
        original, "lines.a.counterbalance.pilot_ratio")
