"""`benchmarks/storage_size.py` runs a spec and reports what its database holds per
evaluated individual, on SQLite and (replayed) on Postgres (no size is judged here: the
figures are the README's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from sqlalchemy import Engine

from tests.server.storage.conftest import postgres_admin  # noqa: F401

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "storage_size.py"
TINY = {
    "name": "tiny",
    "seed": 2,
    "evaluation": {"copies": 2, "steps": 40},
    "ga": {"population_size": 6, "generations": 3},
}


def _measure(tmp_path: Path, *extra: str) -> dict:
    spec = tmp_path / "tiny.yaml"
    spec.write_text(yaml.safe_dump(TINY))
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--spec", str(spec), "--json", *extra],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_storage_benchmark_reports_bytes_per_evaluated_individual(tmp_path: Path) -> None:
    figures = _measure(tmp_path)
    sqlite = figures["sqlite"]
    assert sqlite["evaluated_individuals"] == 6 * 3
    assert sqlite["bytes_per_individual"] == sqlite["bytes"] / 18
    assert set(sqlite["blob_bytes_per_individual"]) == {"populations", "result_chunks"}


@pytest.mark.postgres
def test_the_storage_benchmark_replays_the_run_into_postgres(
    tmp_path: Path,
    postgres_admin: Engine,  # noqa: F811
) -> None:
    admin_url = postgres_admin.url.render_as_string(hide_password=False)
    figures = _measure(tmp_path, "--postgres", admin_url)
    assert figures["postgres"]["evaluated_individuals"] == 6 * 3
    assert figures["postgres"]["bytes"] > 0
