"""Schema validation and YAML loading: each error names the file, the dotted key and the problem."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hydrobench.config import (
    Check,
    ConfigError,
    Field,
    Issue,
    ListField,
    Section,
    deep_merge,
    greater_than,
    less_than,
    load,
    load_yaml,
    validate,
)
from hydrobench.model.errors import HydrobenchError

FILE = 'bench.yaml'

SCHEMA = Section(
    {
        'name': Field('string', 'bench'),
        'supply': Section(
            {
                'pressure': Field(
                    'pressure',
                    100,
                    unit='bar',
                    min=0,
                    max='400 bar',
                    doc='supply pressure (gauge)',
                    source='pump datasheet',
                ),
                'relief': Field('pressure', 120, unit='bar', min=0),
                'flow': Field(
                    'flow', required=True, unit='l/min', min=0, min_exclusive=True, doc='pump flow'
                ),
            },
            checks=[greater_than('relief', 'pressure')],
        ),
        'valve': Section(
            {
                'tau': Field(
                    'time', 10, unit='ms', min=0, min_exclusive=True, source='valve datasheet'
                ),
                'model': Field(
                    'choice', 'first_order', choices=('first_order', 'second_order', 'static')
                ),
                'k_table': ListField('orifice', 2, 8, default=['1e-7', '2e-7'], min=0),
                'enabled': Field('bool', True),
            }
        ),
        'cylinder': Section(
            {
                'bore_diameter': Field(
                    'length', required=True, unit='mm', min=0, min_exclusive=True
                ),
                'rod_diameter': Field('length', required=True, unit='mm', min=0),
                'dead_volume': Field('volume', '0.1 l', min=0),
                'stroke': Field('length', unit='mm', min=0, min_exclusive=True),
            },
            checks=[less_than('rod_diameter', 'bore_diameter')],
        ),
        'load': Section(
            {'mass': Field('mass', required=True, min=0), 'substeps': Field('integer', 1, min=1)},
            optional=True,
        ),
    }
)

GOOD: dict[str, Any] = {
    'supply': {'flow': '40 l/min'},
    'cylinder': {'bore_diameter': 40, 'rod_diameter': '20 mm'},
}


def errors_of(data: Any, schema: Section = SCHEMA, **kwargs: Any) -> ConfigError:
    """Validate data that must fail and return the error."""
    with pytest.raises(ConfigError) as err:
        validate(data, schema, FILE, **kwargs)
    return err.value


def only_issue(data: Any) -> Issue:
    """The single issue of data that must fail with exactly one problem."""
    error = errors_of(data)
    assert len(error.issues) == 1, str(error)
    return error.issues[0]


def with_(**sections: dict[str, Any]) -> dict[str, Any]:
    """GOOD with some sections' keys replaced."""
    return deep_merge(GOOD, sections)


# --- successful validation -------------------------------------------------------------


def test_valid_config_converted_to_si_with_defaults() -> None:
    cfg = validate(GOOD, SCHEMA, FILE)
    assert cfg['name'] == 'bench'
    assert cfg['supply']['pressure'] == 1e7
    assert cfg['supply']['flow'] == pytest.approx(40 / 60000)
    assert cfg['valve']['tau'] == pytest.approx(0.01)
    assert cfg['valve']['model'] == 'first_order'
    assert cfg['valve']['k_table'] == [1e-7, 2e-7]
    assert cfg['valve']['enabled'] is True
    assert cfg['cylinder']['bore_diameter'] == pytest.approx(0.04)
    assert cfg['cylinder']['rod_diameter'] == pytest.approx(0.02)
    assert cfg['cylinder']['dead_volume'] == pytest.approx(1e-4)
    assert cfg['cylinder']['stroke'] is None
    assert cfg['load'] is None


def test_optional_section_present_is_validated() -> None:
    cfg = validate(with_(load={'mass': '25 kg'}), SCHEMA, FILE)
    assert cfg['load'] == {'mass': 25.0, 'substeps': 1}


def test_null_means_default() -> None:
    cfg = validate(with_(valve={'tau': None}, load=None), SCHEMA, FILE)
    assert cfg['valve']['tau'] == pytest.approx(0.01)
    assert cfg['load'] is None


def test_result_does_not_share_default_lists() -> None:
    first = validate(GOOD, SCHEMA, FILE)
    first['valve']['k_table'].append(1.0)
    assert validate(GOOD, SCHEMA, FILE)['valve']['k_table'] == [1e-7, 2e-7]


def test_input_not_modified() -> None:
    data = with_(valve={'tau': '5 ms'})
    validate(data, SCHEMA, FILE)
    assert data['valve'] == {'tau': '5 ms'}


# --- one test per error kind -----------------------------------------------------------


def test_unknown_key_suggests_close_match() -> None:
    issue = only_issue(with_(valve={'tua': '5 ms'}))
    assert (issue.file, issue.key) == (FILE, 'valve.tua')
    assert issue.problem == "unknown key (did you mean 'tau'?)"
    assert str(issue) == "bench.yaml: valve.tua: unknown key (did you mean 'tau'?)"


def test_unknown_key_without_close_match_lists_allowed() -> None:
    issue = only_issue(with_(valve={'colour': 'red'}))
    assert issue.key == 'valve.colour'
    assert 'unknown key (allowed: tau, model, k_table, enabled)' in issue.problem


def test_unknown_top_level_section() -> None:
    issue = only_issue(with_(cylindre={'bore_diameter': 40}))
    assert issue.key == 'cylindre'
    assert "did you mean 'cylinder'?" in issue.problem


def test_non_text_key() -> None:
    issue = only_issue(with_(valve={True: 1}))
    assert issue.key == 'valve.True'
    assert 'quote it' in issue.problem


def test_missing_required_value() -> None:
    issue = only_issue({'supply': {}, 'cylinder': GOOD['cylinder']})
    assert (issue.file, issue.key) == (FILE, 'supply.flow')
    assert issue.problem.startswith('missing required value: pump flow (a flow')
    assert 'plain numbers are in l/min' in issue.problem


def test_missing_section_reports_its_required_values() -> None:
    error = errors_of({'supply': GOOD['supply']})
    assert [i.key for i in error.issues] == ['cylinder.bore_diameter', 'cylinder.rod_diameter']


def test_list_where_number_expected() -> None:
    issue = only_issue(with_(valve={'tau': [1, 2]}))
    assert issue.key == 'valve.tau'
    assert issue.problem == "expected a time (e.g. '10 ms'), got a list"


def test_string_that_is_not_a_quantity() -> None:
    issue = only_issue(with_(supply={'pressure': 'high'}))
    assert issue.key == 'supply.pressure'
    assert "'high' is not a quantity" in issue.problem


def test_unknown_unit() -> None:
    issue = only_issue(with_(supply={'pressure': '35 barr'}))
    assert issue.key == 'supply.pressure'
    assert "unknown unit 'barr'" in issue.problem and "did you mean 'bar'?" in issue.problem


def test_wrong_unit_kind() -> None:
    issue = only_issue(with_(supply={'pressure': '35 l/min'}))
    assert str(issue) == "bench.yaml: supply.pressure: '35 l/min' is a flow, expected a pressure"


def test_below_min() -> None:
    issue = only_issue(with_(cylinder={'dead_volume': '-1 l'}))
    assert issue.key == 'cylinder.dead_volume'
    assert issue.problem == 'must be at least 0 m^3, got -0.001 m^3'


def test_zero_where_min_exclusive() -> None:
    issue = only_issue(with_(valve={'tau': 0}))
    assert issue.key == 'valve.tau'
    assert issue.problem == 'must be greater than 0 ms, got 0 ms'


def test_above_max_shown_in_field_unit() -> None:
    issue = only_issue(with_(supply={'pressure': '50 MPa'}))
    assert issue.key == 'supply.pressure'
    assert issue.problem == 'must be at most 400 bar, got 500 bar'


def test_invalid_choice_lists_allowed() -> None:
    issue = only_issue(with_(valve={'model': 'first-order'}))
    assert issue.key == 'valve.model'
    assert "invalid choice 'first-order'" in issue.problem
    assert "'first_order', 'second_order', 'static'" in issue.problem
    assert "did you mean 'first_order'?" in issue.problem


def test_wrong_type_for_bool_and_integer_and_string() -> None:
    error = errors_of(with_(valve={'enabled': 'maybe'}, load={'mass': 1, 'substeps': 2.5}, name=3))
    problems = {i.key: i.problem for i in error.issues}
    assert problems['valve.enabled'] == "expected true or false, got a string ('maybe')"
    assert problems['load.substeps'] == 'expected an integer, got a number (2.5)'
    assert problems['name'] == 'expected a text string, got a number (3) (quote it)'


def test_section_that_is_not_a_mapping() -> None:
    issue = only_issue(with_(valve=[1, 2]))
    assert issue.key == 'valve'
    assert 'expected a section' in issue.problem and 'got a list' in issue.problem


def test_list_field_element_error_has_index() -> None:
    issue = only_issue(with_(valve={'k_table': ['1e-7', '3 bar']}))
    assert issue.key == 'valve.k_table[1]'
    assert issue.problem == "'3 bar' is a pressure, expected an orifice coefficient"


def test_list_field_length() -> None:
    issue = only_issue(with_(valve={'k_table': ['1e-7']}))
    assert issue.key == 'valve.k_table'
    assert issue.problem == 'expected at least 2 values, got 1'


def test_list_field_not_a_list() -> None:
    issue = only_issue(with_(valve={'k_table': '1e-7'}))
    assert issue.key == 'valve.k_table'
    assert 'expected a list of values' in issue.problem


def test_failing_cross_check_shows_values() -> None:
    issue = only_issue(with_(cylinder={'bore_diameter': 40, 'rod_diameter': 50}))
    assert issue.key == 'cylinder.rod_diameter'
    assert issue.problem == (
        'must be smaller than bore_diameter (rod_diameter = 50 mm, bore_diameter = 40 mm)'
    )


def test_cross_check_skipped_when_section_has_errors() -> None:
    issue = only_issue(with_(supply={'pressure': '500 bar', 'relief': '120 bar'}))
    assert issue.key == 'supply.pressure'
    assert issue.problem == 'must be at most 400 bar, got 500 bar'


def test_cross_check_skipped_for_absent_optional_value() -> None:
    schema = Section(
        {'a': Field('length', 1.0), 'b': Field('length')}, checks=[less_than('a', 'b')]
    )
    assert validate({}, schema, FILE) == {'a': 1.0, 'b': None}
    assert 'must be smaller than b' in str(errors_of({'b': 0.5}, schema))


def test_tuple_check_and_dotted_keys() -> None:
    schema = Section(
        {'pump': Section({'flow': Field('flow', 1.0)}), 'valve': Section({'rated': Field('flow')})},
        checks=[
            (
                lambda c: c['valve']['rated'] >= c['pump']['flow'],
                'valve.rated',
                'must cover the pump flow',
                ('pump.flow',),
            )
        ],
    )
    error = errors_of({'valve': {'rated': '30 l/min'}, 'pump': {'flow': '40 l/min'}}, schema)
    assert error.key == 'valve.rated'
    assert error.problem == (
        'must cover the pump flow (valve.rated = 0.0005 m^3/s, pump.flow = 0.000666667 m^3/s)'
    )


def test_all_errors_reported_together() -> None:
    data = {
        'supply': {'pressure': '35 l/min'},
        'valve': {'tau': -1, 'tua': 3, 'model': 'nope'},
        'cylinder': {'bore_diameter': 40},
    }
    error = errors_of(data)
    keys = [i.key for i in error.issues]
    assert keys == [
        'supply.pressure',
        'supply.flow',
        'valve.tua',
        'valve.tau',
        'valve.model',
        'cylinder.rod_diameter',
    ]
    lines = str(error).splitlines()
    assert len(lines) == len(keys)
    assert all(line.startswith('bench.yaml: ') for line in lines)
    assert lines[2] == "bench.yaml: valve.tua: unknown key (did you mean 'tau'?)"
    assert isinstance(error, HydrobenchError)


def test_error_attributes_and_format() -> None:
    error = ConfigError('a.yaml', 'valve.tau', 'must be greater than 0 ms')
    assert (error.file, error.key) == ('a.yaml', 'valve.tau')
    assert error.problem == 'must be greater than 0 ms'
    assert str(error) == 'a.yaml: valve.tau: must be greater than 0 ms'
    assert str(ConfigError('a.yaml', '', 'file not found')) == 'a.yaml: file not found'


def test_top_level_not_a_mapping() -> None:
    error = errors_of([1, 2])
    assert str(error) == 'bench.yaml: top level must be a mapping of keys, got a list'


def test_partial_mode_checks_only_given_keys() -> None:
    assert validate({'valve': {'tau': '5 ms'}}, SCHEMA, 'scenario.yaml', partial=True) == {
        'valve': {'tau': pytest.approx(0.005)}
    }
    with pytest.raises(ConfigError) as err:
        validate({'valve': {'tua': 1}}, SCHEMA, 'scenario.yaml', partial=True)
    assert str(err.value) == "scenario.yaml: valve.tua: unknown key (did you mean 'tau'?)"


# --- schema definition errors are programming errors -----------------------------------


@pytest.mark.parametrize(
    'make',
    [
        lambda: Field('presure'),
        lambda: Field('time', -1, min=0),
        lambda: Field('time', '5 bar'),
        lambda: Field('time', 1, required=True),
        lambda: Field('choice', 'c', choices=('a', 'b')),
        lambda: Field('time', choices=('a',)),
        lambda: Field('string', unit='bar'),
        lambda: Field('pressure', unit='l/min'),
        lambda: ListField('length', 2, 1),
        lambda: ListField('length', 2, default=[1]),
        lambda: Section({'a.b': Field('time')}),
        lambda: Section({'a': Field('time')}, checks=[less_than('a', 'b')]),
    ],
)
def test_bad_schema_definition_raises_value_error(make: Any) -> None:
    with pytest.raises(ValueError):
        make()


def test_check_object_and_field_show() -> None:
    check = Check(lambda c: True, 'a', 'never fails', 'b')
    assert check.involves == ('b',)
    assert Field('pressure', unit='bar').show(3.5e6) == '35 bar'


# --- loader ----------------------------------------------------------------------------


def write(tmp_path: Path, name: str, text: str) -> str:
    """Write a YAML file and return its path as a string."""
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return str(path)


BENCH_YAML = """\
supply:
  flow: 40 l/min
  pressure: 35 bar
cylinder:
  bore_diameter: 40 mm
  rod_diameter: 20   # mm
"""


def test_load_valid_file(tmp_path: Path) -> None:
    cfg = load(write(tmp_path, 'bench.yaml', BENCH_YAML), SCHEMA)
    assert cfg['supply']['pressure'] == 3.5e6
    assert cfg['cylinder']['rod_diameter'] == pytest.approx(0.02)


def test_load_reports_file_key_problem(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', BENCH_YAML.replace('35 bar', '35 l/min'))
    with pytest.raises(ConfigError) as err:
        load(path, SCHEMA)
    assert str(err.value) == f"{path}: supply.pressure: '35 l/min' is a flow, expected a pressure"


def test_missing_file(tmp_path: Path) -> None:
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert str(err.value) == f'{path}: file not found'


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='is a directory'):
        load_yaml(tmp_path)


def test_unreadable_file(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_bytes(b'a: \xff\xfe\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert err.value.file == str(path)
    assert 'not UTF-8' in err.value.problem


def test_yaml_syntax_error_has_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', 'supply:\n  flow: 40 l/min\n  pressure: [35 bar\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    message = str(err.value)
    assert message.startswith(f'{path}: YAML syntax error at line 4, column 1: ')
    assert '\n' not in message and 'Traceback' not in message


def test_yaml_bad_indentation(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', 'supply:\n  flow: 1\n pressure: 2\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert 'YAML syntax error at line 3, column 2' in err.value.problem


def test_unsafe_tag_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', 'a: !!python/object:os.system {}\n')
    with pytest.raises(ConfigError, match='line 1, column 4'):
        load_yaml(path)


def test_top_level_list_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', '- 1\n- 2\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert str(err.value) == f'{path}: top level must be a mapping of keys, got a list'


def test_empty_file_rejected(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', '# nothing\n')
    with pytest.raises(ConfigError, match='file is empty'):
        load_yaml(path)


def test_duplicate_key_names_dotted_key_and_lines(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', 'valve:\n  tau: 5 ms\n  model: static\n  tau: 6 ms\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert str(err.value) == f'{path}: valve.tau: duplicate key (line 4, first given on line 2)'


def test_duplicate_key_in_list_item(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', 'steps:\n  - {t: 1, t: 2}\n')
    with pytest.raises(ConfigError) as err:
        load_yaml(path)
    assert err.value.key == 'steps[0].t'


def test_merge_keys_are_not_duplicates(tmp_path: Path) -> None:
    text = 'base: &b\n  tau: 5 ms\nvalve:\n  <<: *b\n  tau: 6 ms\n'
    assert load_yaml(write(tmp_path, 'bench.yaml', text))['valve'] == {'tau': '6 ms'}


# --- layering --------------------------------------------------------------------------


def test_deep_merge() -> None:
    base = {'a': {'x': 1, 'y': [1, 2]}, 'b': 2}
    override = {'a': {'y': [3]}, 'c': {'z': 1}}
    merged = deep_merge(base, override)
    assert merged == {'a': {'x': 1, 'y': [3]}, 'b': 2, 'c': {'z': 1}}
    assert base == {'a': {'x': 1, 'y': [1, 2]}, 'b': 2}
    merged['c']['z'] = 5
    assert override['c']['z'] == 1


def test_override_values_win(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', BENCH_YAML)
    scenario = write(tmp_path, 'scenario.yaml', 'supply:\n  pressure: 50 bar\n')
    cfg = load(bench, SCHEMA, [scenario])
    assert cfg['supply']['pressure'] == 5e6
    assert cfg['supply']['flow'] == pytest.approx(40 / 60000)


def test_override_errors_name_the_override_file(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', BENCH_YAML + 'valve:\n  tau: 0\n')
    scenario = write(
        tmp_path, 'scenario.yaml', 'supply:\n  pressur: 50 bar\ncylinder:\n  rod_diameter: 60 mm\n'
    )
    with pytest.raises(ConfigError) as err:
        load(bench, SCHEMA, [scenario])
    assert [str(i) for i in err.value.issues] == [
        f"{scenario}: supply.pressur: unknown key (did you mean 'pressure'?)",
        f'{bench}: valve.tau: must be greater than 0 ms, got 0 ms',
        (
            f'{scenario}: cylinder.rod_diameter: must be smaller than bore_diameter '
            '(rod_diameter = 60 mm, bore_diameter = 40 mm)'
        ),
    ]


def test_override_new_section_attributed_to_override(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', BENCH_YAML)
    scenario = write(tmp_path, 'scenario.yaml', 'load:\n  mas: 3 kg\n')
    with pytest.raises(ConfigError) as err:
        load(bench, SCHEMA, [scenario])
    assert {(i.file, i.key) for i in err.value.issues} == {
        (scenario, 'load.mas'),
        (scenario, 'load.mass'),
    }


def test_missing_values_are_attributed_to_base(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', 'supply:\n  flow: 40 l/min\ncylinder: {}\n')
    scenario = write(tmp_path, 'scenario.yaml', 'cylinder:\n  stroke: 200 mm\n')
    with pytest.raises(ConfigError) as err:
        load(bench, SCHEMA, [scenario])
    assert {(i.file, i.key) for i in err.value.issues} == {
        (bench, 'cylinder.bore_diameter'),
        (bench, 'cylinder.rod_diameter'),
    }


def test_later_override_replaces_earlier_attribution(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', BENCH_YAML)
    first = write(tmp_path, 'first.yaml', 'load:\n  mass: -1 kg\n')
    second = write(tmp_path, 'second.yaml', 'load: {mass: -2}\n')
    with pytest.raises(ConfigError) as err:
        load(bench, SCHEMA, [first, second])
    assert str(err.value) == f'{second}: load.mass: must be at least 0 kg, got -2 kg'


def test_override_syntax_error_names_override(tmp_path: Path) -> None:
    bench = write(tmp_path, 'bench.yaml', BENCH_YAML)
    scenario = write(tmp_path, 'scenario.yaml', 'supply: [\n')
    with pytest.raises(ConfigError) as err:
        load(bench, SCHEMA, [scenario])
    assert err.value.file == scenario


def test_yaml_float_quirks_are_handled(tmp_path: Path) -> None:
    path = write(tmp_path, 'bench.yaml', BENCH_YAML + 'load:\n  mass: 1e3\n')
    assert load(path, SCHEMA)['load']['mass'] == 1000.0
    path = write(tmp_path, 'inf.yaml', BENCH_YAML + 'load:\n  mass: .inf\n')
    with pytest.raises(ConfigError, match="load.mass: 'inf' is not a finite number"):
        load(path, SCHEMA)
