"""`umevo db upgrade`, `serve`, `coordinator` and `run` against databases as a new user meets
them: never migrated, not created yet, unreachable, refusing the login; and the write-ahead
log an embedded run leaves. Each runs the real command and reads what the person reads."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest
from sqlalchemy import Engine, text
from sqlalchemy.engine import make_url

from tests.server.storage.conftest import (  # noqa: F401
    fresh_postgres_database,
    postgres_admin,
)
from tests.server.storage.test_readiness import HEAD
from tests.services import POSTGRES_URL, postgres_database_url, postgres_server
from tests.serving import REPO, free_port, start_serve, stop, wait_until_serving

TOKEN = "cli-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
TINY = {
    "name": "tiny",
    "seed": 1,
    "ga": {"population_size": 6, "generations": 12},
    "evaluation": {"steps": 150, "copies": 2},
}
TINY_SPEC = """\
name: tiny
seed: 1
ga: {population_size: 6, generations: 12}
evaluation: {steps: 150, copies: 2}
"""


def umevo(
    *args: str, tmp_path: Path, database_url: str | None = None, timeout_s: float = 120
) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("UMEVO_")}
    env |= {"UMEVO_DATA_DIR": str(tmp_path / "data"), "UMEVO_WORKERS": "1"}
    if database_url is not None:
        env["UMEVO_DATABASE_URL"] = database_url
    return subprocess.run(
        [sys.executable, "-m", "server.cli.main", *args],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def assert_one_line_refusal(result: subprocess.CompletedProcess[str], *phrases: str) -> str:
    """Exit status 1, no traceback, one line on stderr containing every phrase."""
    output = result.stdout + result.stderr
    assert result.returncode == 1, output
    assert "Traceback" not in output
    assert "Application startup complete" not in output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, output
    for phrase in phrases:
        assert phrase in lines[0], output
    return lines[0]


@pytest.fixture
def unmigrated_postgres(postgres_admin: Engine) -> object:  # noqa: F811
    with fresh_postgres_database(postgres_admin) as url:
        yield url


@pytest.fixture
def missing_postgres(postgres_admin: Engine) -> object:  # noqa: F811
    """The URL of a database that does not exist (and is dropped again if a test creates it)."""
    name = f"umevo_test_missing_{os.getpid()}"
    yield postgres_database_url(name)
    with postgres_admin.connect() as connection:
        connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))


def test_serve_refuses_a_never_migrated_postgres_database_in_one_line(
    unmigrated_postgres: str, tmp_path: Path
) -> None:
    result = umevo(
        "serve", "--port", str(free_port()), tmp_path=tmp_path, database_url=unmigrated_postgres
    )
    line = assert_one_line_refusal(result, "not migrated", f"head {HEAD}", "run umevo db upgrade")
    assert line.startswith("umevo: the database schema")


def test_coordinator_refuses_a_never_migrated_postgres_database_in_one_line(
    unmigrated_postgres: str, tmp_path: Path
) -> None:
    result = umevo("coordinator", tmp_path=tmp_path, database_url=unmigrated_postgres)
    assert_one_line_refusal(result, "not migrated", "run umevo db upgrade")


def test_db_upgrade_names_a_missing_database_and_how_to_create_it(
    missing_postgres: str, tmp_path: Path
) -> None:
    result = umevo("db", "upgrade", tmp_path=tmp_path, database_url=missing_postgres)
    name = make_url(missing_postgres).database
    host, port = postgres_server()
    assert_one_line_refusal(
        result,
        f'the database "{name}" does not exist',
        f"createdb -h {host} -p {port} -U {make_url(missing_postgres).username} {name}",
        f'CREATE DATABASE "{name}"',
        "umevo db upgrade --create",
    )


def test_db_upgrade_create_creates_the_missing_database_then_serve_accepts_it(
    missing_postgres: str, tmp_path: Path
) -> None:
    result = umevo("db", "upgrade", "--create", tmp_path=tmp_path, database_url=missing_postgres)
    assert result.returncode == 0, result.stderr
    name = make_url(missing_postgres).database
    host, port = postgres_server()
    assert result.stdout.splitlines() == [
        f'created database "{name}" on {host}:{port}',
        f"database at revision {HEAD}",
    ]
    again = umevo("db", "upgrade", "--create", tmp_path=tmp_path, database_url=missing_postgres)
    assert again.stdout.splitlines() == [f"database at revision {HEAD}"]  # nothing to create


def test_db_upgrade_explains_an_unreachable_server(tmp_path: Path) -> None:
    url = make_url(POSTGRES_URL).set(port=free_port(), database="umevo").render_as_string()
    result = umevo("db", "upgrade", tmp_path=tmp_path, database_url=url)
    assert_one_line_refusal(result, "cannot reach PostgreSQL at", "start the server")


def test_db_upgrade_explains_a_refused_login(
    postgres_admin: Engine,  # noqa: F811
    tmp_path: Path,
) -> None:
    url = make_url(POSTGRES_URL).set(username="umevo_no_such_role", password=None)
    result = umevo("db", "upgrade", tmp_path=tmp_path, database_url=url.render_as_string())
    assert_one_line_refusal(
        result, "refused the login of user 'umevo_no_such_role'", "UMEVO_DATABASE_URL"
    )


def test_db_upgrade_create_makes_the_folder_of_a_sqlite_database(tmp_path: Path) -> None:
    database = tmp_path / "deep" / "er" / "umevo.sqlite"
    result = umevo(
        "db", "upgrade", "--create", tmp_path=tmp_path, database_url=f"sqlite:///{database}"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[-1] == f"database at revision {HEAD}"
    assert database.is_file()


def test_an_embedded_run_leaves_an_empty_write_ahead_log(tmp_path: Path) -> None:
    spec = tmp_path / "tiny.yaml"
    spec.write_text(TINY_SPEC)
    result = umevo("run", str(spec), "--out", str(tmp_path / "out"), tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "stored as experiment" in result.stdout
    wal = tmp_path / "data" / "umevo.sqlite-wal"
    assert not wal.exists() or wal.stat().st_size == 0


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


@contextmanager
def serving(
    tmp_path: Path, database_url: str | None = None
) -> Iterator[tuple[httpx.Client, Path, subprocess.Popen[bytes]]]:
    port = free_port()
    log_path = tmp_path / "serve.log"
    env = {"UMEVO_API_TOKEN": TOKEN, "UMEVO_WORKERS": "1"}
    if database_url is not None:
        env["UMEVO_DATABASE_URL"] = database_url
    process = start_serve(tmp_path / "data", port, log_path, env)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_serving(url, process, log_path)
        with httpx.Client(base_url=url, timeout=30) as client:
            yield client, log_path, process
    finally:
        stop(process)


def test_a_run_served_by_umevo_serve_empties_the_write_ahead_log_and_shutdown_keeps_it_so(
    tmp_path: Path,
) -> None:
    with serving(tmp_path) as (client, log_path, process):
        experiment_id = client.post("/experiments", json=TINY, headers=AUTH).json()["id"]
        wait_for(
            lambda: client.get(f"/experiments/{experiment_id}").json()["status"] == "completed",
            "the run to complete",
        )
        wal = tmp_path / "data" / "umevo.sqlite-wal"
        # Truncated when the run reached its final state, while the server goes on serving.
        wait_for(lambda: not wal.exists() or wal.stat().st_size == 0, "an empty -wal")
        assert client.get("/experiments").json()["items"][0]["status"] == "completed"
        stop(process)
        assert "Application shutdown complete" in log_path.read_text()
        assert not wal.exists() or wal.stat().st_size == 0


def test_a_schema_dropped_under_umevo_serve_gives_503s_and_one_log_line(
    postgres_admin: Engine,  # noqa: F811
    tmp_path: Path,
) -> None:
    from server.storage.engine import create_engine_for
    from server.storage.migrate import upgrade
    from server.storage.models import Base

    with fresh_postgres_database(postgres_admin) as url:
        upgrade(url)
        with serving(tmp_path, database_url=url) as (client, log_path, process):
            assert client.get("/health").json()["database"] == {"ok": True, "error": None}
            engine = create_engine_for(url)
            with engine.begin() as connection:  # someone drops the schema
                Base.metadata.drop_all(connection)
                connection.execute(text("DROP TABLE alembic_version"))
            engine.dispose()

            health = client.get("/health")
            assert health.status_code == 503
            assert health.json()["database"]["error"].endswith(": run umevo db upgrade")
            submitted = client.post("/experiments", json=TINY, headers=AUTH)
            assert submitted.status_code == 503
            assert "umevo db upgrade" in submitted.json()["detail"][0]["fix"]
            wait_for(lambda: "coordinator waiting:" in log_path.read_text(), "the log line")
            stop(process)
            log = log_path.read_text()
            assert log.count("coordinator waiting: the database schema is not migrated") == 1
            assert "Traceback" not in log
