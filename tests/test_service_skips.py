"""A missing service skips with one line that names what is missing and the fix (and under
CI=true fails with it): an unreachable Redis or PostgreSQL, a user who may not create
databases, a Chromium that is not there. A database the URL names but the server lacks is
no reason to skip: the tests create their own from the server's ``postgres`` database."""

from __future__ import annotations

import uuid
from collections.abc import Callable

import pytest
from sqlalchemy import Engine, text
from sqlalchemy.engine import make_url

from tests import services
from tests.server.storage.conftest import postgres_admin  # noqa: F401
from tests.serving import free_port


def skip_reason(monkeypatch: pytest.MonkeyPatch, call: Callable[..., object], *args: str) -> str:
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception) as skipped:
        call(*args)
    return str(skipped.value)


def test_an_unreachable_redis_is_named_with_how_to_start_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    port = free_port()
    reason = skip_reason(monkeypatch, services.redis_connection, f"redis://127.0.0.1:{port}/0")
    assert reason.startswith(f"Redis is not reachable at 127.0.0.1:{port} (")
    assert f"start it (e.g. 'redis-server --port {port} --save \"\" --daemonize yes')" in reason
    assert reason.endswith("or point UMEVO_TEST_REDIS_URL at a running server")


def test_under_ci_a_missing_service_fails_with_the_same_reason(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    port = free_port()
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception) as failed:
        services.redis_connection(f"redis://127.0.0.1:{port}/0")
    assert f"Redis is not reachable at 127.0.0.1:{port}" in str(failed.value)
    assert str(failed.value).endswith("CI=true, so this test must run, not skip.")


def test_an_unreachable_postgres_is_named_with_how_to_start_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    port = free_port()
    url = f"postgresql+psycopg://postgres@127.0.0.1:{port}/test"
    monkeypatch.setattr(services, "POSTGRES_URL", url)
    reason = skip_reason(monkeypatch, services.postgres_admin_engine)
    assert reason.startswith(f"PostgreSQL is not reachable at 127.0.0.1:{port} (")
    assert reason.endswith(
        "start it (e.g. 'pg_ctlcluster 15 main start') or point UMEVO_TEST_POSTGRES_URL at a "
        "running server"
    )


def test_a_database_the_server_lacks_is_no_reason_to_skip(
    postgres_admin: Engine,  # noqa: F811
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    missing = services.postgres_database_url(f"umevo_never_created_{uuid.uuid4().hex[:8]}")
    monkeypatch.setattr(services, "POSTGRES_URL", missing)
    engine = services.postgres_admin_engine()  # on the server's postgres database instead
    try:
        with engine.connect() as connection:
            assert connection.execute(text("SELECT current_database()")).scalar() == "postgres"
    finally:
        engine.dispose()


def test_a_user_who_may_not_create_databases_is_told_the_grant(
    postgres_admin: Engine,  # noqa: F811
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    role = f"umevo_test_nocreate_{uuid.uuid4().hex[:8]}"
    with postgres_admin.connect() as connection:
        connection.execute(text(f'CREATE ROLE "{role}" LOGIN NOCREATEDB'))
    try:
        url = make_url(services.POSTGRES_URL).set(username=role, password=None)
        monkeypatch.setattr(services, "POSTGRES_URL", url.render_as_string(hide_password=False))
        reason = skip_reason(monkeypatch, services.postgres_admin_engine)
    finally:
        with postgres_admin.connect() as connection:
            connection.execute(text(f'DROP ROLE IF EXISTS "{role}"'))
    if "refused the login" in reason:
        services.service_missing(f"the server wants a password from a new role: {reason}")
    host, port = services.postgres_server()
    assert reason.startswith(
        f"user '{role}' of UMEVO_TEST_POSTGRES_URL may not create databases on PostgreSQL at "
        f"{host}:{port}"
    )
    assert f"run 'ALTER ROLE \"{role}\" CREATEDB;' as a superuser" in reason


def test_a_missing_chromium_is_named_with_the_apt_command(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(services, "CHROMIUM", "/nonexistent/chromium")
    reason = skip_reason(monkeypatch, services.chromium_path)
    assert reason == (
        "Chromium is not at /nonexistent/chromium; install it with 'apt-get update && apt-get "
        "install -y chromium' (Debian, Ubuntu) or point UMEVO_TEST_CHROMIUM at the executable"
    )
