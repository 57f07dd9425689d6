"""Every service the tests reach, named by one set of variables that only this module reads,
and the one rule for a missing service: skip saying what is missing and how to fix it, fail
under CI=true, where a missing service must never pass as a skip.

==============================  =============================================================
``UMEVO_TEST_POSTGRES_URL``     a PostgreSQL server on which the tests create (and drop) a
                                fresh database per test; default ``DEFAULT_POSTGRES_URL``.
                                Its database need not exist: they then connect to the
                                server's ``postgres`` database to create theirs.
``UMEVO_TEST_REDIS_URL``        a Redis database the tests share with unique key names;
                                default ``DEFAULT_REDIS_URL``.
``UMEVO_TEST_FAULT_REDIS_URL``  a Redis database of its own that the fault tests empty
                                (FLUSHDB); default database ``FAULT_REDIS_DATABASE`` on the
                                server of ``UMEVO_TEST_REDIS_URL``.
``UMEVO_TEST_ATTACK_REDIS_URL`` a Redis database of its own for the identity-attack tests
                                (they empty it too); default database
                                ``ATTACK_REDIS_DATABASE`` on the same server. Under
                                pytest-xdist (``make test``) every test that empties
                                either database is in one ``xdist_group``
                                (``tests/conftest.py``): they run one after another on
                                one worker, so each worker needs no databases of its own.
``UMEVO_TEST_CHROMIUM``         the Chromium the dashboard tests drive; default
                                ``DEFAULT_CHROMIUM``.
``UMEVO_TEST_TIME_FACTOR``      multiplies every deadline a test waits on (``deadline_s``);
                                default 1. The deadlines hold under a load of 8 on two cores;
                                raise it on a slower or busier machine.
==============================  =============================================================

No test names a host or port of these services itself (``tests/test_service_ports.py``).
"""

from __future__ import annotations

import os
import shutil
from typing import Any, NoReturn

import pytest
from redis import Redis
from redis.exceptions import RedisError
from sqlalchemy import Engine, create_engine, text
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import DBAPIError
from sqlalchemy.pool import NullPool

POSTGRES_URL_ENV = "UMEVO_TEST_POSTGRES_URL"
REDIS_URL_ENV = "UMEVO_TEST_REDIS_URL"
FAULT_REDIS_URL_ENV = "UMEVO_TEST_FAULT_REDIS_URL"
ATTACK_REDIS_URL_ENV = "UMEVO_TEST_ATTACK_REDIS_URL"
CHROMIUM_ENV = "UMEVO_TEST_CHROMIUM"
TIME_FACTOR_ENV = "UMEVO_TEST_TIME_FACTOR"

DEFAULT_POSTGRES_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
DEFAULT_REDIS_URL = "redis://127.0.0.1:6379/0"
DEFAULT_CHROMIUM = "/usr/bin/chromium"
FAULT_REDIS_DATABASE = 7
ATTACK_REDIS_DATABASE = 11
#: Where the tests connect to create their databases when the URL's own does not exist.
MAINTENANCE_DATABASE = "postgres"
CONNECT_TIMEOUT_S = 3
CHROMIUM_INSTALL = "apt-get update && apt-get install -y chromium"


def service_missing(reason: str) -> NoReturn:
    """Skip with ``reason`` (what is missing and the fix); fail with it under CI=true."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}. CI=true, so this test must run, not skip.")
    pytest.skip(reason)


def _own_redis_url(redis_url: str, variable: str, database: int) -> str:
    """``variable``, else database ``database`` on the server of ``redis_url``."""
    explicit = os.environ.get(variable)
    if explicit:
        return explicit
    base = Redis.from_url(redis_url).connection_pool.connection_kwargs.get("db", 0)
    if int(base) == database:
        raise pytest.UsageError(
            f"{REDIS_URL_ENV}={redis_url} uses database {database}, which some tests empty; "
            f"choose another database or set {variable}"
        )
    scheme, _, rest = redis_url.partition("://")
    server = rest.split("/", 1)[0].split("?", 1)[0]
    return f"{scheme}://{server}/{database}"


def _time_factor() -> float:
    raw = os.environ.get(TIME_FACTOR_ENV, "1")
    try:
        factor = float(raw)
    except ValueError:
        factor = float("nan")
    if not factor >= 1.0:
        raise pytest.UsageError(
            f"{TIME_FACTOR_ENV}={raw!r} is not a number of at least 1; unset it or give e.g. 2"
        )
    return factor


POSTGRES_URL = os.environ.get(POSTGRES_URL_ENV) or DEFAULT_POSTGRES_URL
REDIS_URL = os.environ.get(REDIS_URL_ENV) or DEFAULT_REDIS_URL
FAULT_REDIS_URL = _own_redis_url(REDIS_URL, FAULT_REDIS_URL_ENV, FAULT_REDIS_DATABASE)
ATTACK_REDIS_URL = _own_redis_url(REDIS_URL, ATTACK_REDIS_URL_ENV, ATTACK_REDIS_DATABASE)
CHROMIUM = os.environ.get(CHROMIUM_ENV) or DEFAULT_CHROMIUM
TIME_FACTOR = _time_factor()


def deadline_s(seconds: float) -> float:
    """How long a test may wait for something that takes ``seconds`` on a loaded machine."""
    return seconds * TIME_FACTOR


def postgres_server(url: str | None = None) -> tuple[str, int]:
    """The host and port of ``url`` (``UMEVO_TEST_POSTGRES_URL``) as psql defaults them."""
    parsed = make_url(url or POSTGRES_URL)
    return parsed.host or "localhost", parsed.port or 5432


def postgres_database_url(database: str, url: str | None = None) -> str:
    """``url`` (``UMEVO_TEST_POSTGRES_URL``) with its database replaced (password kept)."""
    return (
        make_url(url or POSTGRES_URL).set(database=database).render_as_string(hide_password=False)
    )


def _first_line(exc: DBAPIError) -> str:
    raw = str(exc.orig if exc.orig is not None else exc).strip()
    lines = [line.strip() for line in raw.splitlines() if line.strip()]
    fatal = [line for line in lines if "FATAL:" in line]
    line = (fatal or lines or ["no detail"])[0]
    return line.split("FATAL:", 1)[-1].strip().removeprefix("connection failed: ")


def _admin_engine(url: URL) -> Engine:
    return create_engine(
        url,
        isolation_level="AUTOCOMMIT",
        poolclass=NullPool,
        connect_args={"connect_timeout": CONNECT_TIMEOUT_S},
    )


def _database_missing(exc: DBAPIError) -> bool:
    reason = _first_line(exc)
    return reason.startswith("database") and "does not exist" in reason


def _postgres_trouble(url: URL, exc: DBAPIError) -> str:
    host, port = postgres_server(url.render_as_string(hide_password=False))
    reason = _first_line(exc)
    wanted = make_url(POSTGRES_URL).database
    if _database_missing(exc):
        return (
            f'PostgreSQL at {host}:{port} answers but has neither the database "{wanted}" of '
            f'{POSTGRES_URL_ENV} nor "{MAINTENANCE_DATABASE}" to connect to; create one with '
            f"'createdb -h {host} -p {port} -U {url.username or 'postgres'} {wanted}'"
        )
    if "role" in reason or "authentication" in reason or "password" in reason:
        return (
            f"PostgreSQL at {host}:{port} refused the login of user {url.username!r} ({reason}); "
            f"fix the user and password in {POSTGRES_URL_ENV}"
        )
    return (
        f"PostgreSQL is not reachable at {host}:{port} ({reason}); start it (e.g. "
        f"'pg_ctlcluster 15 main start') or point {POSTGRES_URL_ENV} at a running server"
    )


def postgres_admin_engine() -> Engine:
    """An AUTOCOMMIT engine on ``UMEVO_TEST_POSTGRES_URL``'s server, for creating and dropping
    the tests' databases; skips (fails under CI=true) saying what is missing and the fix."""
    parsed = make_url(POSTGRES_URL)
    candidates = [parsed]
    if parsed.database != MAINTENANCE_DATABASE:
        candidates.append(parsed.set(database=MAINTENANCE_DATABASE))
    trouble = ""
    for candidate in candidates:
        engine = _admin_engine(candidate)
        try:
            with engine.connect() as connection:
                may_create = connection.execute(
                    text(
                        "SELECT rolcreatedb OR rolsuper FROM pg_roles WHERE rolname = current_user"
                    )
                ).scalar()
        except DBAPIError as exc:
            engine.dispose()
            trouble = _postgres_trouble(candidate, exc)
            if _database_missing(exc):
                continue  # the server is up: its maintenance database will do
            break
        if not may_create:
            engine.dispose()
            host, port = postgres_server(POSTGRES_URL)
            service_missing(
                f"user {parsed.username!r} of {POSTGRES_URL_ENV} may not create databases on "
                f"PostgreSQL at {host}:{port}, and every postgres test needs a fresh one; run "
                f"'ALTER ROLE \"{parsed.username}\" CREATEDB;' as a superuser, or name a user "
                "who may"
            )
        return engine
    service_missing(trouble)


def redis_connection(url: str = REDIS_URL, variable: str = REDIS_URL_ENV, **options: Any) -> Redis:
    """A connection (``Redis.from_url`` ``options``) to the Redis at ``url`` that answered a
    PING; skips (fails under CI=true) saying what is missing and the fix."""
    connection = Redis.from_url(url, **({"socket_connect_timeout": 2} | options))
    try:
        connection.ping()
    except RedisError as exc:
        connection.close()
        kwargs = connection.connection_pool.connection_kwargs
        host, port = kwargs.get("host", "localhost"), kwargs.get("port", 6379)
        service_missing(
            f"Redis is not reachable at {host}:{port} ({exc}); start it (e.g. "
            f"'redis-server --port {port} --save \"\" --daemonize yes') or point {variable} "
            "at a running server"
        )
    return connection


def chromium_path() -> str:
    """The Chromium executable the browser tests drive; skips (fails under CI=true) naming the
    path looked at and how to install it."""
    found = shutil.which(CHROMIUM)
    if found is not None:
        return found
    service_missing(
        f"Chromium is not at {CHROMIUM}; install it with '{CHROMIUM_INSTALL}' (Debian, Ubuntu) "
        f"or point {CHROMIUM_ENV} at the executable"
    )


def tool_missing(tool: str, package: str, needed_for: str) -> NoReturn:
    """Skip (fail under CI=true): the executable ``tool`` is not on PATH."""
    service_missing(
        f"{tool} is not on PATH, so {needed_for}; install it with "
        f"'apt-get install -y {package}' (Debian, Ubuntu)"
    )
