"""Health, workers and Prometheus metrics of the service."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

from server.api.schemas import Check, HealthOut, WorkerOut, WorkersOut
from server.errors import ServiceUnavailable
from server.settings import Settings
from server.storage.base import Storage
from server.storage.records import ExperimentRecord, ExperimentStatus

log = logging.getLogger("umevo.api")

REDIS_TIMEOUT_S = 1.0
RATE_WINDOW_S = 60.0
_SCAN_PAGE = 200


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
    try:
        storage.list_experiments(limit=1)
        database = Check(ok=True)
    except Exception as exc:
        log.warning("health: database check failed", exc_info=exc)
        database = Check(ok=False, error=_failure(exc))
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


# -- workers -----------------------------------------------------------------------------------


def workers(settings: Settings) -> WorkersOut:
    if not settings.redis_url:
        return WorkersOut(kind="local", processes=settings.workers, workers=[])
    try:
        with redis_connection(settings.redis_url) as client:
            return WorkersOut(kind="rq", processes=None, workers=_rq_workers(client))
    except Exception as exc:
        raise ServiceUnavailable(
            f"Redis at UMEVO_REDIS_URL is {_failure(exc)}",
            field="redis",
            fix="start Redis or check UMEVO_REDIS_URL; GET /health shows what is reachable",
        ) from exc


def _rq_workers(client: Any) -> list[WorkerOut]:
    from rq import Worker

    found = []
    for worker in Worker.all(connection=client):
        heartbeat = getattr(worker, "last_heartbeat", None)
        found.append(
            WorkerOut(
                name=str(worker.name),
                hostname=getattr(worker, "hostname", None),
                state=str(worker.get_state()),
                queues=list(worker.queue_names()),
                successful_job_count=int(getattr(worker, "successful_job_count", 0) or 0),
                failed_job_count=int(getattr(worker, "failed_job_count", 0) or 0),
                last_heartbeat=_aware(heartbeat) if isinstance(heartbeat, datetime) else None,
            )
        )
    return found


def _aware(moment: datetime) -> datetime:
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)


# -- metrics -----------------------------------------------------------------------------------


@dataclass
class MetricsCache:
    """Evaluation counts of experiments that can no longer change (final for over a window).

    Without it every scrape would read the whole generation history of every experiment.
    """

    evaluations: dict[str, int] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _evaluations(
    storage: Storage, record: ExperimentRecord, since: datetime, cache: MetricsCache
) -> tuple[int, int]:
    """(all evaluations, evaluations in generations completed after ``since``)."""
    with cache.lock:
        cached = cache.evaluations.get(record.id)
    if cached is not None:
        return cached, 0
    total = recent = 0
    for generation in storage.generation_history(record.id):
        total += generation.evaluations
        if generation.finished_at is not None and generation.finished_at >= since:
            recent += generation.evaluations
    settled = record.finished_at is not None and record.finished_at < since
    if record.status.is_final and settled:
        with cache.lock:
            cache.evaluations[record.id] = total
    return total, recent


def metrics_text(storage: Storage, settings: Settings, cache: MetricsCache) -> str:
    """The service's metrics in the Prometheus text exposition format (version 0.0.4)."""
    now = datetime.now(UTC)
    since = now - timedelta(seconds=RATE_WINDOW_S)
    lines = [
        "# HELP umevo_experiments Experiments by status.",
        "# TYPE umevo_experiments gauge",
    ]
    for status in ExperimentStatus:
        count = storage.list_experiments(status=status, limit=1).total
        lines.append(f'umevo_experiments{{status="{status.value}"}} {count}')
    total = recent = 0
    offset = 0
    while True:
        page = storage.list_experiments(limit=_SCAN_PAGE, offset=offset)
        for record in page.items:
            all_, last = _evaluations(storage, record, since, cache)
            total += all_
            recent += last
        offset += len(page.items)
        if not page.items or offset >= page.total:
            break
    lines += [
        "# HELP umevo_evaluations_total Individuals evaluated, over all experiments.",
        "# TYPE umevo_evaluations_total counter",
        f"umevo_evaluations_total {total}",
        "# HELP umevo_evaluations_per_second Evaluations per second in generations completed "
        "during the last minute.",
        "# TYPE umevo_evaluations_per_second gauge",
        f"umevo_evaluations_per_second {recent / RATE_WINDOW_S:.6g}",
    ]
    lines += _dispatch_metrics(settings)
    return "\n".join(lines) + "\n"


def _dispatch_metrics(settings: Settings) -> list[str]:
    depth, live = 0, settings.workers
    up: int | None = None
    if settings.redis_url:
        try:
            from rq import Queue, Worker

            with redis_connection(settings.redis_url) as client:
                depth = int(Queue(settings.queue, connection=client).count)
                live = len(Worker.all(connection=client))
            up = 1
        except Exception as exc:
            log.warning("metrics: redis unreachable", exc_info=exc)
            depth, live, up = 0, 0, 0
    lines = [
        "# HELP umevo_queue_depth Evaluation jobs waiting in the RQ queue (0 without Redis).",
        "# TYPE umevo_queue_depth gauge",
        f"umevo_queue_depth {depth}",
        "# HELP umevo_live_workers RQ workers alive, or local evaluation processes.",
        "# TYPE umevo_live_workers gauge",
        f"umevo_live_workers {live}",
    ]
    if up is not None:
        lines += [
            "# HELP umevo_redis_up 1 when Redis answered this scrape.",
            "# TYPE umevo_redis_up gauge",
            f"umevo_redis_up {up}",
        ]
    return lines
