"""Sweeps: a grid of experiments over spec fields and seeds, submitted as one group."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from server.api.deps import ReadCacheDep, SettingsDep, StorageDep, Writer, require_reader
from server.api.group_schemas import SweepCheckOut, SweepOut, SweepPageOut
from server.api.read_cache import JSONBytes, json_bytes
from server.api.services import sweeps as service
from server.api.services.quotas import CONFIRM_HEADER, confirmed
from server.errors import ErrorResponse

router = APIRouter(prefix="/sweeps", tags=["sweeps"], dependencies=[Depends(require_reader)])

SweepId = Annotated[str, Path(min_length=1, max_length=64, description="e.g. swp-1a2b3c")]
_BODY = {
    "requestBody": {
        "required": True,
        "description": "a spec with a sweep section: {grid: {dotted field: [values]}, seeds}",
        "content": {
            "application/json": {"schema": {"type": "object"}},
            "application/yaml": {"schema": {"type": "object"}},
            "text/plain": {"schema": {"type": "string"}},
        },
    }
}
_READ_ERRORS: dict[int | str, dict[str, object]] = {
    401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
    404: {"model": ErrorResponse, "description": "no such sweep"},
    422: {"model": ErrorResponse, "description": "invalid parameters"},
}


@router.post(
    "",
    status_code=201,
    response_model=SweepOut,
    responses={
        401: {"model": ErrorResponse, "description": "token missing or wrong"},
        409: {"model": ErrorResponse, "description": "Idempotency-Key reused for another sweep"},
        428: {
            "model": ErrorResponse,
            "description": "the grid is estimated above UMEVO_CONFIRM_CORE_HOURS in all: "
            "send 'Confirm-Compute: yes'",
        },
        429: {
            "model": ErrorResponse,
            "description": "the token's quota of unfinished experiments or core-hours",
        },
        413: {"model": ErrorResponse, "description": "body above UMEVO_MAX_BODY_BYTES"},
        422: {
            "model": ErrorResponse,
            "description": "not YAML/JSON, an unknown grid field, an invalid experiment, "
            "above UMEVO_MAX_SWEEP_EXPERIMENTS or another server limit",
        },
    },
    openapi_extra=_BODY,
)
async def submit_sweep(
    request: Request,
    storage: StorageDep,
    settings: SettingsDep,
    owner: Writer,
    response: Response,
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            min_length=1,
            max_length=200,
            description="retrying a POST with the same key returns the same sweep",
        ),
    ] = None,
    confirm_compute: Annotated[
        str | None,
        Header(
            alias=CONFIRM_HEADER,
            max_length=16,
            description="'yes' confirms a grid estimated above UMEVO_CONFIRM_CORE_HOURS",
        ),
    ] = None,
) -> SweepOut:
    """Queue every experiment of the sweep as one group: all of them, or none; with the
    confirmation its estimated compute needs and within the token's quotas."""
    body = await request.body()
    created = await run_in_threadpool(
        service.submit,
        storage,
        settings,
        body,
        owner,
        idempotency_key,
        confirmed(confirm_compute),
    )
    response.headers["Location"] = f"/sweeps/{created.id}"
    return created


@router.post(
    "/validate",
    response_model=SweepCheckOut,
    responses={
        401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
        422: {"model": ErrorResponse, "description": "as POST /sweeps"},
    },
    openapi_extra=_BODY,
)
async def validate_sweep(request: Request, settings: SettingsDep) -> SweepCheckOut:
    """What the sweep expands to and its estimated compute, checked as a submission would
    be; stores nothing."""
    body = await request.body()
    return await run_in_threadpool(service.check, body, settings)


@router.get("", response_model=SweepPageOut, responses=_READ_ERRORS)
async def list_sweeps(
    storage: StorageDep,
    cache: ReadCacheDep,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> Response:
    """Sweeps, newest first, with how many of their experiments are in each status."""
    body = await cache.get(
        ("sweeps", limit, offset), lambda: json_bytes(service.page(storage, limit, offset))
    )
    return JSONBytes(body)


@router.get("/{sweep_id}", response_model=SweepOut, responses=_READ_ERRORS)
async def get_sweep(sweep_id: SweepId, storage: StorageDep, cache: ReadCacheDep) -> Response:
    """The sweep's configurations and every experiment with its configuration and seed."""
    body = await cache.get(("sweep", sweep_id), lambda: json_bytes(service.get(storage, sweep_id)))
    return JSONBytes(body)
