"""Service processes: `umevo db upgrade`, `serve`, `coordinator`, `worker`."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from server.heap import freeze_startup_heap
from server.settings import Settings, get_settings


def open_storage(settings: Settings, migrate: bool) -> Any:
    """The configured storage; migrate first when asked (the embedded default always does).

    A database this process does not migrate must be reachable and at the migrations' head:
    otherwise the process exits with one line saying what is wrong and what to run.
    """
    from server.storage import SqlStorage
    from server.storage import migrate as migrations

    url = settings.resolved_database_url()
    with _one_line_errors():
        if settings.database_url is None:
            settings.data_dir.mkdir(parents=True, exist_ok=True)
            migrations.upgrade(url)
        elif migrate:
            _reachable(url)
            migrations.upgrade(url)
        else:
            migrations.require_current(url)
    return SqlStorage.from_url(url)


def check_database(settings: Settings) -> None:
    """Exit with one line unless the configured database can be served as it is (the embedded
    default is migrated by the server itself)."""
    from server.storage import migrate as migrations

    try:  # the token (and the embedded SQLite) live there whatever the database
        settings.data_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise SystemExit(
            f"umevo: cannot use the data folder {settings.data_dir} ({error}); set "
            "UMEVO_DATA_DIR to a folder this user can create and write"
        ) from None
    if settings.database_url is not None:
        with _one_line_errors():
            migrations.require_current(settings.resolved_database_url())


@contextmanager
def _one_line_errors() -> Iterator[None]:
    """A database that is unreachable, missing or not migrated ends the command with one line
    on stderr (the message names the fix), never a traceback."""
    from server.storage import DatabaseUnavailable, SchemaNotReady

    try:
        yield
    except (DatabaseUnavailable, SchemaNotReady) as error:
        raise SystemExit(f"umevo: {error}") from None


def _reachable(url: str) -> None:
    from server.storage.database import ensure_reachable

    ensure_reachable(url)


def _db_upgrade(args: argparse.Namespace) -> int:
    from server.storage import migrate
    from server.storage.database import create_database

    settings = get_settings()
    url = settings.resolved_database_url()
    with _one_line_errors():
        if (settings.database_url is None or args.create) and create_database(url):
            print(f"created database {_shown(url)}")
        _reachable(url)
        migrate.upgrade(url)
    print(f"database at revision {migrate.current_revision(url)}")
    return 0


def _shown(url: str) -> str:
    from server.storage.engine import normalise_url

    parsed = normalise_url(url)
    if parsed.get_backend_name() == "postgresql":
        return f'"{parsed.database}" on {parsed.host or "localhost"}:{parsed.port or 5432}'
    return f"folder {Path(parsed.database or '').parent}"


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server.app import create_app
    from server.coordinator.background import BackgroundCoordinator

    settings = get_settings()
    check_database(settings)
    factory = None if args.no_coordinator else BackgroundCoordinator
    app = create_app(settings=settings, coordinator_factory=factory)
    freeze_startup_heap()
    uvicorn.run(
        app,
        host=args.host or settings.host,
        port=args.port or settings.port,
        log_level="info",
        # Clients close idle pooled connections themselves before this (their expiry is
        # shorter), so none sends a request on a connection the server is closing.
        timeout_keep_alive=settings.keep_alive_s,
    )
    return 0


def _coordinator(args: argparse.Namespace) -> int:
    from server.coordinator.background import deployment_coordinator, run_loop

    settings = get_settings()
    storage = open_storage(settings, migrate=False)
    coordinator, identity = deployment_coordinator(storage, settings)
    executor = coordinator.executor
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    freeze_startup_heap()
    print(f"umevo coordinator {coordinator.owner} started", file=sys.stderr, flush=True)
    try:
        run_loop(coordinator, stop)
    finally:
        executor.close()
        storage.checkpoint(truncate=True)
        storage.close()
        identity.release()
    return 0


def _worker(args: argparse.Namespace) -> int:
    """0 when stopped by a signal (or an emptied queue with --burst); 75 when stopped by RQ's
    shutdown command over Redis, so that `restart: on-failure` policies restart it."""
    import worker.jobs
    from server.execution.signing import parse_token
    from worker.worker import ShutdownCommandError, run_worker

    settings = get_settings()
    url = args.redis_url or settings.redis_url
    if not url:
        raise ValueError("a worker needs Redis: set UMEVO_REDIS_URL or pass --redis-url")
    if settings.worker_token is not None:
        worker.jobs.use_token(parse_token(settings.worker_token.get_secret_value()))
    try:
        run_worker(
            url,
            queues=(settings.queue,),
            burst=args.burst,
            name=args.name,
            heartbeat_s=settings.worker_heartbeat_s,
        )
    except ShutdownCommandError as stopped:
        return stopped.exit_status
    return 0


def add_service_commands(sub: Any) -> None:
    db = sub.add_parser("db", help="database maintenance")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    upgrade = db_sub.add_parser("upgrade", help="apply the Alembic migrations (UMEVO_DATABASE_URL)")
    upgrade.add_argument(
        "--create",
        action="store_true",
        help="create the database first if it does not exist (Postgres: CREATE DATABASE "
        "through the 'postgres' database; SQLite: the file's folder)",
    )
    upgrade.set_defaults(handler=_db_upgrade)

    serve = sub.add_parser("serve", help="the REST API with an embedded coordinator")
    serve.add_argument("--host", help="address to listen on (default UMEVO_HOST, 127.0.0.1)")
    serve.add_argument("--port", type=int, help="port to listen on (default UMEVO_PORT, 8000)")
    serve.add_argument("--no-coordinator", action="store_true", help="API only")
    serve.set_defaults(handler=_serve)

    coordinator = sub.add_parser("coordinator", help="a standalone coordinator process")
    coordinator.set_defaults(handler=_coordinator)

    worker = sub.add_parser("worker", help="an RQ worker evaluating chromosomes (needs only Redis)")
    worker.add_argument("--redis-url", help="default: UMEVO_REDIS_URL")
    worker.add_argument("--name", help="the worker's name in RQ and /workers (default: RQ's)")
    worker.add_argument("--burst", action="store_true", help="exit when the queue is empty")
    worker.set_defaults(handler=_worker)
