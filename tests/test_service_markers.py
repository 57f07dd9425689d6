"""`pytest -m "redis or postgres"` selects every test that reaches those services, also those
whose module carries no marker (`tests/conftest.py` marks them by their fixtures)."""

from __future__ import annotations

import subprocess
import sys

from tests.serving import REPO


def collected(marker: str, *paths: str) -> list[str]:
    command = ["pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-m", marker]
    done = subprocess.run(
        [sys.executable, "-m", *command, *paths],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode in (0, 5), done.stdout + done.stderr  # 5: nothing selected
    return [line for line in done.stdout.splitlines() if "::" in line]


def test_a_test_using_a_postgres_fixture_is_selected_by_the_postgres_marker() -> None:
    ids = collected("postgres", "tests/server/storage/test_readiness.py")
    assert (
        "tests/server/storage/test_readiness.py::"
        "test_a_missing_postgres_database_is_named_with_how_to_create_it"
    ) in ids
    assert (
        "tests/server/storage/test_readiness.py::test_a_migrated_database_passes_the_check[postgres]"
        in ids
    )
    assert not [i for i in ids if i.endswith("[sqlite]")]


def test_a_test_using_the_redis_sandbox_is_selected_by_the_redis_marker() -> None:
    ids = collected("redis", "tests/worker/test_heartbeat.py", "tests/core/sim")
    assert ids and all(i.startswith("tests/worker/test_heartbeat.py::") for i in ids)
    assert (
        "tests/worker/test_heartbeat.py::test_the_worker_beats_while_a_long_batch_evaluates_in_its_process"
        in ids
    )
