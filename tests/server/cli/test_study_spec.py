"""`umevo study spec KEY` prints the exact, complete spec a run of the paper study ran, so a
person can `umevo run` it; examples/paper-study-basic.yaml is that command's output."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from core.study.plan import budget_for
from core.study.runs import every_run
from server.specs import load_spec_file
from server.study.run_specs import default_report, recorded_choices, run_spec_yaml
from tests.serving import REPO

#: each edition's kept full-budget runs: (edition, how many)
KEPT = {2: 175, 3: 295}


def umevo(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=os.environ | {"PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )


def digest(spec_json: dict[str, Any]) -> str:
    """The digest a study run's idempotency key carries (core.study.plan.spec_digest): of
    the full dump, without `evaluation.kernel` on kernel 1 (the key it had before)."""
    dump = json.loads(json.dumps(spec_json))
    if dump["evaluation"].get("kernel") == 1:
        del dump["evaluation"]["kernel"]
    return hashlib.sha256(json.dumps(dump, sort_keys=True).encode()).hexdigest()[:16]


def test_the_study_basic_example_is_what_study_spec_prints_for_basic_i_seed_1() -> None:
    done = umevo("study", "spec", "basic/I/seed-1")
    assert done.returncode == 0, done.stderr
    example = REPO / "examples" / "paper-study-basic.yaml"
    assert done.stdout == example.read_text(), (
        "examples/paper-study-basic.yaml is out of date: regenerate it with "
        "umevo study spec basic/I/seed-1 > examples/paper-study-basic.yaml"
    )
    assert done.stdout.startswith("# Run basic/I/seed-1 of `umevo study paper --budget full`")
    spec = load_spec_file(example).spec  # what `umevo run examples/paper-study-basic.yaml` runs
    assert spec.ga.mutation == "gaussian" and spec.organiser.variable_scaling == "normalised"
    assert (spec.ga.population_size, spec.ga.generations, spec.evaluation.copies) == (100, 500, 5)
    # the default edition's run: the third edition's readings of the model, on kernel 2
    assert (spec.evaluation.charging, spec.evaluation.kernel) == ("at_rest_no_drain", 2)


@pytest.mark.parametrize("edition", sorted(KEPT))
def test_every_kept_run_of_the_full_study_has_exactly_the_spec_study_spec_prints(
    edition: int, tmp_path: Path
) -> None:
    # The kept runs' idempotency keys digest the specs the full study really submitted.
    budget = budget_for("full", edition)
    report = default_report("full", edition)
    runs = {run.key: run for run in every_run(budget, *recorded_choices(budget, report))}
    files = sorted((report / "runs").glob("*.json"))
    assert len(files) == KEPT[edition] == len(runs)  # every run of the study, each kept once
    for path in files:
        kept = json.loads(path.read_text())
        printed = tmp_path / "spec.yaml"
        printed.write_text(run_spec_yaml(runs[kept["key"]], budget, report, "umevo study spec"))
        spec = load_spec_file(printed).spec
        assert kept["idempotency_key"] == (
            f"umevo-study:{kept['key']}:{digest(spec.model_dump(mode='json'))}"
        ), f"the spec printed for {kept['key']} is not the one the study ran"


@pytest.mark.parametrize("key", ["basic/I/seed-11", "basic/III/seed-1", "nonsense"])
def test_an_unknown_run_is_refused_listing_the_valid_ones(key: str) -> None:
    done = umevo("study", "spec", key)
    assert done.returncode == 2
    assert done.stdout == ""
    err = done.stderr
    assert err.startswith(f"umevo: no run {key!r} in the full study (edition 3); its runs are:")
    for line in (
        "basic/I/seed-N, N = 1-10",
        "generality/1212/seed-N, N = 101-110",
        "seeded/I/seed-N, N = 201-210",
        "search/cma-es/I/seed-N, N = 301-310",
        "tuning/first-edition/seed-N, N = 10000-10002",
    ):
        assert f"\n  {line}\n" in err  # fmt: skip
    assert "e.g. umevo study spec " in err and "Traceback" not in err


def test_a_report_without_recorded_choices_names_the_file_and_the_fix(tmp_path: Path) -> None:
    done = umevo("study", "spec", "basic/I/seed-1", "--report", str(tmp_path))
    assert done.returncode == 2
    assert f"recorded in {tmp_path / 'data.json'}, which cannot be read" in done.stderr
    assert "pass --report" in done.stderr and "umevo study paper --budget full" in done.stderr
