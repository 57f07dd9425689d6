"""What a person reads when `umevo run` or `umevo submit` is given a bad spec file."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.cli.main import main
from tests.server.cli.conftest import write

TYPO = "name: typo\nseed: 1\nga:\n  populaton_size: 10\n  generations: 3\n"


def assert_no_traceback_or_link(err: str) -> None:
    assert "Traceback" not in err
    assert "pydantic" not in err and "https://" not in err


@pytest.mark.parametrize("command", ["run", "submit"])
def test_a_yaml_syntax_error_names_the_file_line_and_column(
    command: str,
    tmp_path: Path,
    settings_env: Callable[..., None],
    api: TestClient,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = write(tmp_path / "broken.yaml", "name: x\nga: {population_size: 10, generations: 3\n")
    assert main([command, path]) == 2
    err = capsys.readouterr().err
    assert f"umevo: {path} is not valid YAML or JSON at line 3, column 1" in err
    assert "    2 | ga: {population_size: 10, generations: 3\n" in err
    assert "while parsing a flow mapping at line 2, column 5" in err
    assert_no_traceback_or_link(err)
    assert api.get("/experiments").json()["total"] == 0


@pytest.mark.parametrize("command", ["run", "submit"])
def test_a_misspelt_field_gets_did_you_mean_and_its_line(
    command: str,
    tmp_path: Path,
    settings_env: Callable[..., None],
    api: TestClient,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = write(tmp_path / "typo.yaml", TYPO)
    assert main([command, path]) == 2
    err = capsys.readouterr().err
    assert f"umevo: {path} is not a valid spec (1 problem):" in err
    assert (
        "line 4: ga.populaton_size=10 is not a spec field; did you mean `population_size`?" in err
    )
    assert "fix: rename ga.populaton_size to ga.population_size" in err
    assert_no_traceback_or_link(err)
    assert api.get("/experiments").json()["total"] == 0


def test_each_invalid_value_is_named_with_what_is_allowed_and_the_fix(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    text = "ga:\n  population_size: 1\nevaluation:\n  fitness_measure: mean\n  steps: many\n"
    assert main(["run", write(tmp_path / "bad.yaml", text)]) == 2
    err = capsys.readouterr().err
    assert "(3 problems)" in err
    assert "line 2: ga.population_size=1 is below the minimum 2; raise it to at least 2" in err
    assert "line 4: evaluation.fitness_measure=\"mean\" is not one of 'sum' or 'min'" in err
    assert 'line 5: evaluation.steps="many" is not a whole number' in err
    assert_no_traceback_or_link(err)
    assert not (tmp_path / "data").exists()  # nothing was stored


def test_submit_words_a_bad_field_as_the_api_does(
    tmp_path: Path,
    settings_env: Callable[..., None],
    api: TestClient,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = write(tmp_path / "typo.yaml", TYPO)
    assert main(["submit", path]) == 2
    err = capsys.readouterr().err
    answer = api.post("/experiments/validate", content=TYPO).json()
    (item,) = answer["detail"]
    assert item["field"] == "ga.populaton_size"
    assert item["message"] in err and item["fix"] in err


def test_a_missing_spec_file_is_named_with_the_fix(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"umevo: no spec file at {tmp_path / 'nope.yaml'}" in err
    assert "fix: give the path of a YAML or JSON spec file" in err


def test_a_bad_setting_names_the_variable_not_a_traceback(
    tmp_path: Path, settings_env: Callable[..., None], capsys: pytest.CaptureFixture[str]
) -> None:
    settings_env(WORKERS="abc")
    path = write(tmp_path / "ok.yaml", "name: ok\n")
    assert main(["run", path]) == 2
    err = capsys.readouterr().err
    assert 'UMEVO_WORKERS="abc" is not a whole number' in err
    assert_no_traceback_or_link(err)
