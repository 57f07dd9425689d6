"""Service health, workers and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import PlainTextResponse

from server.api import metrics as app_metrics
from server.api.deps import ReadCacheDep, SettingsDep, StorageDep, require_reader
from server.api.read_cache import JSONBytes, json_bytes
from server.api.schemas import HealthOut, WorkersOut
from server.api.services import system as service
from server.errors import ErrorResponse

router = APIRouter(tags=["system"])


class PrometheusResponse(PlainTextResponse):
    media_type = app_metrics.CONTENT_TYPE


@router.get(
    "/health",
    response_model=HealthOut,
    responses={
        503: {
            "model": HealthOut,
            "description": "the database or Redis is unreachable, or the schema is not migrated",
        }
    },
)
def health(storage: StorageDep, settings: SettingsDep, response: Response) -> HealthOut:
    """Whether the database answers at the newest schema revision (and Redis, when
    configured); open without a token."""
    result = service.health(storage, settings)
    if result.status != "ok":
        response.status_code = 503
    return result


@router.get(
    "/workers",
    response_model=WorkersOut,
    dependencies=[Depends(require_reader)],
    responses={
        401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
        503: {"model": ErrorResponse, "description": "Redis is unreachable"},
    },
)
async def workers(storage: StorageDep, settings: SettingsDep, cache: ReadCacheDep) -> Response:
    """Live RQ workers (or the embedded local process pool), and the workers quarantined
    because a result of theirs did not survive the coordinator's re-evaluation."""

    def build() -> bytes:
        return json_bytes(service.workers(storage, settings))

    if settings.redis_url:  # live workers come from Redis' heartbeats, not from storage
        return JSONBytes(await run_in_threadpool(build))
    return JSONBytes(await cache.get(("workers",), build))


@router.get(
    "/metrics",
    response_class=PrometheusResponse,
    dependencies=[Depends(require_reader)],
    responses={
        200: {"content": {"text/plain": {}}, "description": "Prometheus text format 0.0.4"},
        401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
    },
)
def metrics(request: Request) -> PrometheusResponse:
    """Experiments by status, evaluations, throughput, rejected results by reason,
    quarantined workers, queue depth, live workers, HTTP requests per route and the
    process's own metrics."""
    return PrometheusResponse(app_metrics.exposition(request.app.state.metrics))
