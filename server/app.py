"""The FastAPI app factory; nothing is built at import time.

``uvicorn --factory server.app:create_app`` serves it with settings from ``UMEVO_*``. The
lifespan builds the storage (migrating an embedded SQLite database first; for Postgres the
operator runs ``umevo db upgrade``, and a database that is unreachable or not at the head
revision stops the start with the fix), resolves the API token and starts the coordinator, and
undoes all of it on shutdown. A ``UMEVO_API_TOKENS_FILE`` is read and checked when the app is
created, so a bad one stops the server before it serves anything.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

from fastapi import Depends, FastAPI
from fastapi.middleware.cors import CORSMiddleware

from server.api.docs import install_api_docs
from server.api.metrics import install_metrics
from server.api.middleware import BodySizeLimit
from server.api.openapi import install_openapi
from server.api.query_params import refuse_unknown_query_parameters
from server.api.read_cache import ReadCache
from server.api.routes import experiments, results, system
from server.api.text_guard import RefuseUnstorableInput
from server.api.token import TokenTable, UserToken, ensure_token, load_tokens_file
from server.api.write_auth import AuthBeforePaths
from server.dashboard import install_dashboard
from server.errors import install_error_handlers
from server.settings import Settings, get_settings
from server.storage import SqlStorage, migrate
from server.storage.base import Storage

log = logging.getLogger("umevo.api")

CoordinatorFactory = Callable[[Storage, Settings], Any]


def create_app(
    settings: Settings | None = None,
    storage: Storage | None = None,
    coordinator_factory: CoordinatorFactory | None = None,
) -> FastAPI:
    """The umevo REST API.

    ``storage`` overrides the one built from ``settings`` (and is then not closed on
    shutdown); ``coordinator_factory(storage, settings)`` is called at startup and must return
    an object whose ``.stop()`` is called at shutdown.
    """
    settings = settings or get_settings()
    users: list[UserToken] = []
    if settings.api_tokens_file is not None:
        users = load_tokens_file(settings.api_tokens_file)  # TokensFileError names the line
        log.info("API tokens: %d user(s) from %s", len(users), settings.api_tokens_file)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        owned = storage is None
        app.state.api_token = settings.api_token or ensure_token(settings.data_dir)
        app.state.tokens = TokenTable(app.state.api_token, users)
        app.state.storage = storage if storage is not None else _build_storage(settings)
        app.state.read_cache = ReadCache(app.state.storage.write_epoch)
        coordinator = None
        try:
            if coordinator_factory is not None:
                coordinator = coordinator_factory(app.state.storage, settings)
            yield
        finally:
            if coordinator is not None:
                coordinator.stop()
            if owned:
                _close(app.state.storage)
            app.state.storage = None

    app = FastAPI(
        title="umevo",
        summary="Distributed evolution of utility-manifold behavioural organisers",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,  # FastAPI's pages load from a CDN: install_api_docs serves them offline
        redoc_url=None,
        dependencies=[Depends(refuse_unknown_query_parameters)],
    )
    app.state.settings = settings
    app.state.storage = None
    install_error_handlers(app)
    install_openapi(app, settings)
    app.include_router(experiments.router)
    app.include_router(results.router)
    app.include_router(system.router)
    install_api_docs(app)  # GET /docs, /redoc and /docs/assets/*
    install_dashboard(app)  # GET / and /dashboard/*: static files calling the routes above
    # Inside the body limit, which bounds what it buffers.
    app.add_middleware(RefuseUnstorableInput)
    app.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)
    # Outside both: a write without a valid token is a 401 whatever its path or body holds.
    app.add_middleware(AuthBeforePaths)
    # Added last = outermost: CORS headers reach even the 401s and the body-limit's 413.
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Confirm-Compute"],
        )
    install_metrics(app, settings)  # outermost of all: counts and times every answer
    return app


def _close(storage: Storage) -> None:
    """Truncate SQLite's write-ahead log (the run is over) and close the pooled connections."""
    try:
        storage.checkpoint(truncate=True)
    except Exception:  # never in the way of a shutdown
        log.warning("storage checkpoint at shutdown failed", exc_info=True)
    close = getattr(storage, "close", None)
    if callable(close):
        close()


def _build_storage(settings: Settings) -> SqlStorage:
    url = settings.resolved_database_url()
    if settings.database_url is None:
        # The embedded SQLite database lives in data_dir and is kept migrated by the server.
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        migrate.upgrade(url)
    else:
        # Migrating a shared database is the operator's step: refuse one that is unreachable,
        # never migrated or behind (the error names `umevo db upgrade`) before serving.
        migrate.require_current(url)
    log.info(
        "storage: %s",
        "SQLite in " + str(settings.data_dir)
        if settings.database_url is None
        else "database at UMEVO_DATABASE_URL",
    )
    return SqlStorage.from_url(url)
