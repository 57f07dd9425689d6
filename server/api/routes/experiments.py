"""Experiments: submit, list, read, label, delete, cancel, pause, resume and extend."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, Depends, Header, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from core.spec import ExperimentSpec
from server.api.deps import (
    FiniteBody,
    ReadCacheDep,
    SettingsDep,
    StorageDep,
    Writer,
    require_reader,
)
from server.api.group_schemas import DeletedOut, LabelsIn, LabelsOut
from server.api.read_cache import JSONBytes, json_bytes
from server.api.schemas import ExperimentDetail, ExperimentPageOut, ExtendIn, SpecCheckOut
from server.api.services import experiments as service
from server.api.services import labels, spec_text
from server.api.services.quotas import CONFIRM_HEADER, confirmed
from server.errors import ErrorResponse
from server.storage.records import ExperimentStatus

router = APIRouter(
    prefix="/experiments", tags=["experiments"], dependencies=[Depends(require_reader)]
)

ExperimentId = Annotated[str, Path(min_length=1, max_length=64, description="e.g. exp-1a2b3c")]
_READ_ERRORS: dict[int | str, dict[str, object]] = {
    401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
    404: {"model": ErrorResponse, "description": "no such experiment"},
    422: {"model": ErrorResponse, "description": "invalid parameters"},
}
_WRITE_ERRORS: dict[int | str, dict[str, object]] = {
    **_READ_ERRORS,
    401: {"model": ErrorResponse, "description": "token missing or wrong"},
    403: {
        "model": ErrorResponse,
        "description": "the token's user does not own the experiment (per-user tokens)",
    },
    409: {"model": ErrorResponse, "description": "the status change is not allowed"},
}


@router.post(
    "",
    status_code=201,
    response_model=ExperimentDetail,
    responses={
        401: {"model": ErrorResponse, "description": "token missing or wrong"},
        409: {"model": ErrorResponse, "description": "Idempotency-Key reused for another spec"},
        413: {"model": ErrorResponse, "description": "body above UMEVO_MAX_BODY_BYTES"},
        422: {"model": ErrorResponse, "description": "invalid spec or above a server limit"},
        428: {
            "model": ErrorResponse,
            "description": "estimated above UMEVO_CONFIRM_CORE_HOURS: send 'Confirm-Compute: yes'",
        },
        429: {
            "model": ErrorResponse,
            "description": "the token's unfinished experiments or core-hours in flight are at "
            "UMEVO_QUOTA_EXPERIMENTS or UMEVO_QUOTA_CORE_HOURS",
        },
    },
)
def submit_experiment(
    spec: ExperimentSpec,
    storage: StorageDep,
    settings: SettingsDep,
    owner: Writer,
    _finite: Annotated[None, FiniteBody],  # after Writer: a stranger gets 401, not a 422
    response: Response,
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            min_length=1,
            max_length=200,
            description="retrying a POST with the same key returns the same experiment",
        ),
    ] = None,
    confirm_compute: Annotated[
        str | None,
        Header(
            alias=CONFIRM_HEADER,
            max_length=16,
            description="'yes' confirms a spec estimated above UMEVO_CONFIRM_CORE_HOURS "
            "(as `umevo submit --yes` does)",
        ),
    ] = None,
) -> ExperimentDetail:
    """Queue an experiment; the body is the spec, validated and checked against server limits,
    the confirmation its estimated compute needs and the token's quotas."""
    created = service.submit(
        storage, settings, spec, owner, idempotency_key, confirmed(confirm_compute)
    )
    response.headers["Location"] = f"/experiments/{created.id}"
    return created


@router.post(
    "/validate",
    response_model=SpecCheckOut,
    responses={
        401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
        413: {"model": ErrorResponse, "description": "body above UMEVO_MAX_BODY_BYTES"},
        422: {"model": ErrorResponse, "description": "not YAML/JSON, invalid, or above a limit"},
    },
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/yaml": {"schema": {"type": "object"}},
                "application/json": {"schema": {"type": "object"}},
                "text/plain": {"schema": {"type": "string"}},
            },
        }
    },
)
async def validate_spec(request: Request, settings: SettingsDep) -> SpecCheckOut:
    """Check a spec given as YAML or JSON text, as a submission would; stores nothing.

    The answer is the spec with its defaults filled in, ready to POST to /experiments.
    """
    body = await request.body()
    return await run_in_threadpool(spec_text.check_spec_text, body, settings)


# The reads a dashboard polls are kept between writes (server/api/read_cache.py): ``async``
# so that a kept answer is handed back on the event loop, its build run in the thread pool.


@router.get("", response_model=ExperimentPageOut, responses=_READ_ERRORS)
async def list_experiments(
    storage: StorageDep,
    cache: ReadCacheDep,
    status: ExperimentStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=service.MAX_PAGE)] = 50,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
    archived: Annotated[
        Literal["false", "true", "any"],
        Query(description="false: hide archived experiments; true: only them; any: all"),
    ] = "false",
    tag: Annotated[
        str | None, Query(min_length=1, max_length=64, description="only those with this tag")
    ] = None,
    sweep: Annotated[
        str | None, Query(min_length=1, max_length=64, description="only this sweep's")
    ] = None,
) -> Response:
    """Experiments, newest first; ``total`` counts all matches. Archived ones are left out
    unless ``archived`` says otherwise."""
    shown = {"false": False, "true": True, "any": None}[archived]
    body = await cache.get(
        ("experiments", status, limit, offset, archived, tag, sweep),
        lambda: json_bytes(
            service.page(storage, status, limit, offset, archived=shown, tag=tag, group_id=sweep)
        ),
    )
    return JSONBytes(body)


@router.get("/{experiment_id}", response_model=ExperimentDetail, responses=_READ_ERRORS)
async def get_experiment(
    experiment_id: ExperimentId, storage: StorageDep, cache: ReadCacheDep
) -> Response:
    """Spec, status, progress, best so far, timings and rejected results of one experiment."""
    body = await cache.get(
        ("experiment", experiment_id), lambda: json_bytes(service.get(storage, experiment_id))
    )
    return JSONBytes(body)


@router.patch(
    "/{experiment_id}",
    response_model=LabelsOut,
    responses={**_WRITE_ERRORS, 409: {"model": ErrorResponse, "description": "unused"}},
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": LabelsIn.model_json_schema()}},
        }
    },
)
def label_experiment(
    experiment_id: ExperimentId,
    storage: StorageDep,
    actor: Writer,
    body: Annotated[Any, Body()] = None,
) -> LabelsOut:
    """Tag, untag, note, archive or unarchive (each field given, in one transaction).
    Its owner or the administrator only."""
    return labels.update(storage, experiment_id, body, actor)


@router.delete(
    "/{experiment_id}",
    response_model=DeletedOut,
    responses={
        **_WRITE_ERRORS,
        409: {"model": ErrorResponse, "description": "not final yet: cancel it first"},
    },
)
def delete_experiment(
    experiment_id: ExperimentId, storage: StorageDep, actor: Writer
) -> DeletedOut:
    """Delete a completed, cancelled or failed experiment: every row of it, in every table,
    in one transaction. Irreversible. Its owner or the administrator only."""
    return labels.delete(storage, experiment_id, actor)


@router.post("/{experiment_id}/cancel", response_model=ExperimentDetail, responses=_WRITE_ERRORS)
def cancel_experiment(
    experiment_id: ExperimentId, storage: StorageDep, actor: Writer
) -> ExperimentDetail:
    """Stop for good (final); stored results stay. Its owner or the administrator only."""
    return service.steer(storage, experiment_id, "cancel", actor)


@router.post("/{experiment_id}/pause", response_model=ExperimentDetail, responses=_WRITE_ERRORS)
def pause_experiment(
    experiment_id: ExperimentId, storage: StorageDep, actor: Writer
) -> ExperimentDetail:
    """Stop after the current generation until resumed. Its owner or the administrator only."""
    return service.steer(storage, experiment_id, "pause", actor)


@router.post("/{experiment_id}/resume", response_model=ExperimentDetail, responses=_WRITE_ERRORS)
def resume_experiment(
    experiment_id: ExperimentId, storage: StorageDep, actor: Writer
) -> ExperimentDetail:
    """Continue a paused experiment (a queued one stays queued). Owner or administrator only."""
    return service.steer(storage, experiment_id, "resume", actor)


@router.post(
    "/{experiment_id}/extend",
    response_model=ExperimentDetail,
    responses={
        **_WRITE_ERRORS,
        409: {
            "model": ErrorResponse,
            "description": "not completed, cancelled or paused; no more generations than "
            "stored; or a fitness threshold ended it",
        },
        422: {"model": ErrorResponse, "description": "the new total above a server limit"},
        428: {
            "model": ErrorResponse,
            "description": "the generations left to run estimated above "
            "UMEVO_CONFIRM_CORE_HOURS: send 'Confirm-Compute: yes'",
        },
        429: {
            "model": ErrorResponse,
            "description": "it would take the token above UMEVO_QUOTA_EXPERIMENTS or "
            "UMEVO_QUOTA_CORE_HOURS",
        },
    },
)
def extend_experiment(
    experiment_id: ExperimentId,
    body: ExtendIn,
    storage: StorageDep,
    settings: SettingsDep,
    actor: Writer,
    confirm_compute: Annotated[
        str | None,
        Header(
            alias=CONFIRM_HEADER,
            max_length=16,
            description="'yes' confirms generations estimated above UMEVO_CONFIRM_CORE_HOURS "
            "(as `umevo extend --yes` does)",
        ),
    ] = None,
) -> ExperimentDetail:
    """Give a completed, cancelled or paused experiment more generations: ``generations`` is
    the new total. It goes on from its stored GA state (running again; a paused one stays
    paused), exactly as a run asked for that many from the start. Owner or administrator only.
    Admitted as a submission is: the server's limits, the confirmation its compute needs and
    the token's quotas."""
    return service.extend(
        storage, settings, experiment_id, body.generations, actor, confirmed(confirm_compute)
    )
