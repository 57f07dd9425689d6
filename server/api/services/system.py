"""Health and workers of the service (its Prometheus metrics: :mod:`server.api.metrics`)."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from typing import Any

from server.api.schemas import Check, HealthOut, QuarantineOut, WorkerOut, WorkersOut
from server.errors import ServiceUnavailable
from server.settings import Settings
from server.storage.base import Storage
from server.storage.errors import SchemaNotReady
from server.storage.records import QuarantinedWorker

log = logging.getLogger("umevo.api")

REDIS_TIMEOUT_S = 1.0


@contextmanager
def redis_connection(url: str) -> Iterator[Any]:
    """A Redis client with short timeouts, closed afterwards."""
    import redis

    client = redis.Redis.from_url(
        url, socket_connect_timeout=REDIS_TIMEOUT_S, socket_timeout=REDIS_TIMEOUT_S
    )
    try:
        yield client
    finally:
        client.close()


def _failure(exc: BaseException) -> str:
    # The class name says what failed without echoing hosts, paths or credentials.
    return f"unreachable ({type(exc).__name__})"


# -- health ------------------------------------------------------------------------------------


def health(storage: Storage, settings: Settings) -> HealthOut:
    database = _database_check(storage)
    redis_check = None
    if settings.redis_url:
        try:
            with redis_connection(settings.redis_url) as client:
                client.ping()
            redis_check = Check(ok=True)
        except Exception as exc:
            log.warning("health: redis check failed", exc_info=exc)
            redis_check = Check(ok=False, error=_failure(exc))
    ok = database.ok and (redis_check is None or redis_check.ok)
    return HealthOut(status="ok" if ok else "unavailable", database=database, redis=redis_check)


def _database_check(storage: Storage) -> Check:
    """Reachable and migrated to the head; a schema that is missing or behind is told apart
    from an unreachable database, with the command that fixes it."""
    try:
        storage.check_schema()
        storage.list_experiments(limit=1)
    except SchemaNotReady as exc:
        log.warning("health: %s", exc)
        return Check(ok=False, error=str(exc))  # names the revisions and the fix, no hosts
    except Exception as exc:
        log.warning("health: database check failed", exc_info=exc)
        return Check(ok=False, error=_failure(exc))
    return Check(ok=True)


# -- workers -----------------------------------------------------------------------------------


def workers(storage: Storage, settings: Settings) -> WorkersOut:
    quarantines = storage.quarantined_workers()
    quarantined = [_quarantine_out(q) for q in quarantines]
    if not settings.redis_url:
        return WorkersOut(
            kind="local", processes=settings.workers, workers=[], quarantined=quarantined
        )
    try:
        with redis_connection(settings.redis_url) as client:
            found = _rq_workers(client, quarantines)
    except Exception as exc:
        raise ServiceUnavailable(
            f"Redis at UMEVO_REDIS_URL is {_failure(exc)}",
            field="redis",
            fix="start Redis or check UMEVO_REDIS_URL; GET /health shows what is reachable",
        ) from exc
    return WorkersOut(
        kind="rq", processes=None, queue=settings.queue, workers=found, quarantined=quarantined
    )


def _quarantine_out(q: QuarantinedWorker) -> QuarantineOut:
    return QuarantineOut(
        worker=q.worker,
        experiment_id=q.experiment_id,
        generation=q.generation,
        batch=q.batch,
        reason=q.reason,
        since=q.created_at,
    )


def _rq_workers(client: Any, quarantines: tuple[QuarantinedWorker, ...]) -> list[WorkerOut]:
    from server.execution.rq_workers import live_workers

    # A result names its worker hostname:pid (`worker.jobs.worker_name`); quarantines are
    # newest first, so the first reason per name is the latest.
    reasons: dict[str, str] = {}
    for q in quarantines:
        reasons.setdefault(q.worker, f"{q.experiment_id} generation {q.generation}: {q.reason}")
    found = []
    for worker in live_workers(client):  # a worker three beats past its heartbeat is gone
        heartbeat = getattr(worker, "last_heartbeat", None)
        reason = reasons.get(f"{getattr(worker, 'hostname', None)}:{getattr(worker, 'pid', None)}")
        found.append(
            WorkerOut(
                name=str(worker.name),
                hostname=getattr(worker, "hostname", None),
                state=str(worker.get_state()),
                queues=list(worker.queue_names()),
                successful_job_count=int(getattr(worker, "successful_job_count", 0) or 0),
                failed_job_count=int(getattr(worker, "failed_job_count", 0) or 0),
                last_heartbeat=_aware(heartbeat) if isinstance(heartbeat, datetime) else None,
                quarantined=reason is not None,
                quarantine_reason=reason,
            )
        )
    return found


def _aware(moment: datetime) -> datetime:
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)
