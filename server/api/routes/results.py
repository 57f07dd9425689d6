"""Results: generations, individuals, the best individual and replays."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Path, Query, Response

from server.api.deps import ReadCacheDep, StorageDep, require_reader
from server.api.read_cache import JSONBytes, json_bytes
from server.api.routes.experiments import ExperimentId
from server.api.schemas import ArenaOut, BestOut, GenerationPage, IndividualPage, ReplayOut
from server.api.services import results as service
from server.errors import ErrorResponse

router = APIRouter(
    prefix="/experiments/{experiment_id}", tags=["results"], dependencies=[Depends(require_reader)]
)

_ERRORS: dict[int | str, dict[str, object]] = {
    401: {"model": ErrorResponse, "description": "token missing or wrong (auth_reads)"},
    404: {"model": ErrorResponse, "description": "no such experiment, generation or individual"},
    422: {"model": ErrorResponse, "description": "invalid parameters or a replay too large"},
}
Generation = Annotated[int, Path(ge=0, le=1_000_000)]
GenerationQuery = Annotated[
    int | None, Query(ge=0, le=1_000_000, description="default: the best individual's")
]
IndividualQuery = Annotated[
    int | None, Query(ge=0, le=1_000_000, description="default: the generation's fittest")
]


class PNGResponse(Response):
    media_type = "image/png"


@router.get("/generations", response_model=GenerationPage, responses=_ERRORS)
async def list_generations(
    experiment_id: ExperimentId,
    storage: StorageDep,
    cache: ReadCacheDep,
    limit: Annotated[int, Query(ge=1, le=20_000)] = 1000,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> Response:
    """Per generation: best, mean, min, std, evaluations, wall time and status."""
    body = await cache.get(
        ("generations", experiment_id, limit, offset),
        lambda: json_bytes(service.generations(storage, experiment_id, limit, offset)),
    )
    return JSONBytes(body)


@router.get(
    "/generations/{generation}/individuals", response_model=IndividualPage, responses=_ERRORS
)
def list_individuals(
    experiment_id: ExperimentId,
    generation: Generation,
    storage: StorageDep,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
    chromosomes: bool = True,
) -> IndividualPage:
    """Individuals of one generation by index, with fitness and (optionally) chromosomes."""
    return service.individuals(storage, experiment_id, generation, limit, offset, chromosomes)


@router.get("/best", response_model=BestOut, responses=_ERRORS)
async def get_best(
    experiment_id: ExperimentId, storage: StorageDep, cache: ReadCacheDep
) -> Response:
    """The best individual so far with its utility polynomials and the genome layout."""
    body = await cache.get(
        ("best", experiment_id), lambda: json_bytes(service.best(storage, experiment_id))
    )
    return JSONBytes(body)


@router.get("/arena", response_model=ArenaOut, responses=_ERRORS)
def get_arena(experiment_id: ExperimentId, storage: StorageDep) -> ArenaOut:
    """The resolved arena (bounds, obstacles, starts) and the robot's body and IR geometry."""
    return service.arena(storage, experiment_id)


@router.get("/replay", response_model=ReplayOut, responses=_ERRORS)
def get_replay(
    experiment_id: ExperimentId,
    storage: StorageDep,
    generation: GenerationQuery = None,
    individual: IndividualQuery = None,
    stride: Annotated[
        int | None, Query(ge=1, le=100_000, description="default: the finest within limits")
    ] = None,
) -> ReplayOut:
    """Re-evaluate one individual and return its full trace (subsampled every ``stride``)."""
    return service.replay_out(storage, experiment_id, generation, individual, stride)


@router.get(
    "/replay/arena.png",
    response_class=PNGResponse,
    responses={200: {"content": {"image/png": {}}, "description": "the trails, as PNG"}, **_ERRORS},
)
def get_replay_png(
    experiment_id: ExperimentId,
    storage: StorageDep,
    generation: GenerationQuery = None,
    individual: IndividualQuery = None,
) -> PNGResponse:
    """The replayed copies' trails in the arena, coloured by active behaviour."""
    png = service.arena_png(storage, experiment_id, generation, individual)
    return PNGResponse(content=png)
