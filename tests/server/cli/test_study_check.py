"""`umevo study paper --check`: when the regenerated report differs, the message names the
numeric libraries whose releases differ from the ones the committed report was computed with."""

from __future__ import annotations

import json
from pathlib import Path

from server.cli.study import PROVENANCE, check_failure, library_changes, library_versions


def _provenance(out_dir: Path, libraries: dict[str, str] | None) -> None:
    machine: dict[str, object] = {"cores": 2, "python": "3.11.7"}
    if libraries is not None:
        machine["libraries"] = libraries
    (out_dir / PROVENANCE).write_text(json.dumps({"machine": machine}))


def test_a_report_from_another_scipy_release_is_named_in_the_check_failure(tmp_path: Path) -> None:
    _provenance(tmp_path, library_versions() | {"scipy": "0.0.1"})
    lines = check_failure(tmp_path, ["--- a\n+++ b"], "reduced", 3)
    here = library_versions()["scipy"]
    assert library_changes(tmp_path) == [f"scipy 0.0.1 (report) vs {here} (here)"]
    assert any(f"scipy 0.0.1 (report) vs {here} (here)" in line for line in lines)
    assert lines[-1].startswith(
        "If the change is intended, run 'umevo study paper --budget reduced'"
    )


def test_the_check_failure_of_an_earlier_edition_names_its_edition(tmp_path: Path) -> None:
    _provenance(tmp_path, library_versions())
    assert check_failure(tmp_path, ["d"], "full", 2)[-1] == (
        "If the change is intended, run 'umevo study paper --budget full --edition 2' and commit "
        "the new report."
    )


def test_matching_or_unrecorded_releases_add_no_library_line(tmp_path: Path) -> None:
    _provenance(tmp_path, library_versions())
    assert library_changes(tmp_path) == []
    assert not any("library releases" in line for line in check_failure(tmp_path, ["d"], "full", 3))
    _provenance(tmp_path, None)  # a report written before provenance recorded them
    assert library_changes(tmp_path) == []
    (tmp_path / PROVENANCE).unlink()
    assert library_changes(tmp_path) == []


def test_provenance_records_every_numeric_library() -> None:
    versions = library_versions()
    assert set(versions) == {"numpy", "scipy", "statsmodels", "numba"}
    assert all(v and v[0].isdigit() for v in versions.values())


def test_a_run_window_below_one_is_refused_naming_the_fix(capsys) -> None:  # type: ignore[no-untyped-def]
    import pytest

    from server.cli.main import main

    with pytest.raises(SystemExit) as exit_:
        main(["study", "paper", "--max-running", "0"])
    assert exit_.value.code == 2
    assert "'0' is not a number of runs: give 1 or more" in capsys.readouterr().err
