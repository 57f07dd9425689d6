"""`pytest -m "redis or postgres"` selects every test that reaches those services, also those
whose module carries no marker (`tests/conftest.py` marks them by their fixtures); the tests
that empty a Redis database share one xdist group, so that they never run side by side."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from tests.conftest import FLUSHING_FIXTURES, FLUSHING_GROUP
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


def test_the_tests_that_empty_a_redis_database_share_one_xdist_group() -> None:
    """So that `--dist loadgroup` runs them one after another: no FLUSHDB under another test."""
    ids = collected(
        f"xdist_group(name={FLUSHING_GROUP!r})",
        "tests/reliability/test_faults.py",
        "tests/reliability/test_identity_attack.py",
        "tests/reliability/test_redis_restart.py",  # a private redis-server: no group
    )
    assert (
        "tests/reliability/test_faults.py::test_late_duplicate_from_a_stopped_worker_is_ignored"
        in ids
    )
    assert any(i.startswith("tests/reliability/test_identity_attack.py::") for i in ids)
    assert not [i for i in ids if i.startswith("tests/reliability/test_redis_restart.py")]


def _flushing_functions(path: Path) -> list[ast.FunctionDef]:
    """The functions in ``path`` that call ``.flushdb()``."""
    tree = ast.parse(path.read_text())
    return [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef)
        and any(
            isinstance(call, ast.Call)
            and isinstance(call.func, ast.Attribute)
            and call.func.attr == "flushdb"
            for call in ast.walk(node)
        )
    ]


def test_every_flushdb_of_a_test_is_in_a_fixture_of_the_group_or_a_test_using_one() -> None:
    flushing = {
        f"{path.relative_to(REPO)}::{function.name}": function
        for path in sorted((REPO / "tests").rglob("*.py"))
        for function in _flushing_functions(path)
    }
    assert "tests/reliability/conftest.py::cluster" in flushing  # the check sees them
    outside = [
        where
        for where, function in flushing.items()
        if function.name not in FLUSHING_FIXTURES
        and not FLUSHING_FIXTURES & {a.arg for a in function.args.args}
    ]
    assert not outside, (
        "these functions empty a Redis database but are neither a fixture in "
        "tests.conftest.FLUSHING_FIXTURES nor a test that uses one, so xdist may run them "
        f"beside a test whose keys they delete: {outside}"
    )
