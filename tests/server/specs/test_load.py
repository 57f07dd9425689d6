"""Reading spec texts: where a syntax error is, which field is wrong, and the likely fix."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.specs import SpecError, load_spec_file, load_spec_text


def refusal(text: str, source: str = "spec.yaml") -> SpecError:
    with pytest.raises(SpecError) as caught:
        load_spec_text(text, source)
    return caught.value


def test_yaml_syntax_error_names_the_file_line_and_column_and_shows_the_line() -> None:
    error = refusal("name: x\nga:\n  population_size: 10\n generations: 3\n")
    shown = error.render()
    assert shown.startswith("spec.yaml is not valid YAML or JSON at line 4, column 2:")
    assert "    4 |  generations: 3\n" in shown
    assert error.items[0].value == {"line": 4, "column": 2}


def test_json_syntax_error_names_the_line_and_column() -> None:
    error = refusal('{\n\t"name": "j",\n\t"ga": {"generations": 3,}\n}\n', "spec.json")
    assert "spec.json is not valid YAML or JSON at line 3, column 26" in error.render()


def test_tab_indented_json_is_read() -> None:
    loaded = load_spec_text('{\n\t"name": "j",\n\t"ga": {"generations": 3}\n}\n')
    assert loaded.spec.ga.generations == 3


def test_unknown_field_suggests_the_closest_field_at_its_level() -> None:
    error = refusal("name: x\nga:\n  populaton_size: 10\n")
    (item,) = error.items
    assert item.field == "ga.populaton_size"
    assert "did you mean `population_size`?" in item.message
    assert item.fix == "rename ga.populaton_size to ga.population_size"


def test_unknown_field_without_a_close_match_lists_the_fields_there() -> None:
    (item,) = refusal("evaluation: {zzz: 1}\n").items
    assert "not a spec field" in item.message
    assert "the fields of evaluation are copies, steps, dt_s" in item.message


def test_unknown_field_inside_a_list_item_is_matched_against_that_items_model() -> None:
    text = (
        "arena: {width_m: 1, height_m: 1, robot_starts: [[0.5, 0.5, 0]], obstacles: [{circl: 1}]}"
    )
    items = {item.field: item for item in refusal(text).items}
    assert "did you mean `circle`?" in items["arena.obstacles[0].circl"].message


def test_every_invalid_field_is_listed_with_its_line_value_bound_and_fix() -> None:
    shown = refusal("name: x\nga:\n  population_size: 1\n  generations: 0\n").render()
    assert "spec.yaml is not a valid spec (2 problems):" in shown
    assert "line 3: ga.population_size=1 is below the minimum 2; raise it to at least 2" in shown
    assert "line 4: ga.generations=0 is below the minimum 1; raise it to at least 1" in shown
    assert "pydantic" not in shown and "http" not in shown


def test_a_list_and_an_empty_text_are_refused_saying_what_a_spec_is() -> None:
    assert "spec.yaml is a list, not a mapping" in refusal("- a\n").render()
    assert "spec.yaml holds no spec" in refusal("# only a comment\n").render()
    assert "spec.yaml is empty" in refusal("  \n").render()


def test_a_missing_file_or_a_folder_is_named(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="no spec file at"):
        load_spec_file(tmp_path / "nope.yaml")
    with pytest.raises(SpecError, match="is a folder, not a spec file"):
        load_spec_file(tmp_path)


def test_a_good_file_gives_the_spec_and_the_mapping_to_send(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: ok\nga: {generations: 4}\n")
    loaded = load_spec_file(path)
    assert loaded.spec.ga.generations == 4
    assert loaded.data == {"name": "ok", "ga": {"generations": 4}}
    assert loaded.lines["ga.generations"] == 2


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("name: x\nga:\n  generations: 5\n  generations: 50\n", 4),
        ('{"name": "a",\n "name": "b"}', 2),
    ],
)
def test_a_key_given_twice_is_refused_naming_both_lines(text: str, line: int) -> None:
    error = refusal(text)
    shown = error.render()
    assert f"at line {line}," in shown
    assert "appears twice (first at line" in shown
